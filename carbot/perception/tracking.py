"""Across scans: the column and the walls do not move, the heading changes only as the car turns.

A single scan already gives its answer (`perceive`); the tracker only
rejects the rare one whose heading jumps away from where the last ones put
it, plus what the car turned since (a wrong corner taken for the column
turns the heading by 90° or 180°). A new heading is believed once
`confirm` scans in a row agree on it, so one bad scan at the start cannot
lock the tracker out; so is a first heading from the corners alone (the
column not seen) where another corner's object has fitted the column: a wall
misfitted in one scan can put north a quarter turn off. A heading in another
corner than the one held (more than an eighth of a turn off) counts only from
scans that fit the column exactly.

With no heading yet, a scan that cannot tell north (`walls_ambiguous`: a bin
or a box like the column in another corner, or a corner the scan cannot see
into) still measures each candidate corner's object: how far its faces lie
from where the walls put the column, and how precisely. One scan at a few
metres is too noisy to tell a look-alike a few centimetres off from the
column; many scans are not, since each one's noise is its own. The tracker
adds up each candidate's measurements, scan after scan (`_Evidence`), and
believes the one candidate whose mean fit is exact (`column.is_exact`: both
faces within a centimetre or so of where the column stands) once every other
candidate is measured to be off. The next scans then pass that heading to
`perceive` as their hint, which picks that corner among the candidates.

Whether the column `agrees` with the heading believed: since a scan last saw
the column where that heading puts it, no scan with the heading as its hint
has seen past the column's place. Only then does a scan with no return
towards that place at all take the hint (`perceive`'s `hint_trusted`): far
off that is 4 scans in 10, and a heading a quarter turn off (a look-alike
believed) would otherwise pass every one of them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from carbot.angles import wrap
from carbot.perception.column import EXACT_SIGMAS, WALLS_BIAS, is_exact
from carbot.perception.result import ColumnCandidate, Perception, failed

# The bound an exact fit over many scans must be within: looser than one scan's (column.EXACT_LIMIT),
# since it also needs no other corner's object to fit at all; a far car gets there in a few seconds.
TRACKED_LIMIT = 0.025


@dataclass
class _Evidence:
    """One way north could be (a quarter the walls allow) over the scans so far: how often the scan
    could not rule it out, and its corner's object measured (global frame its heading gives)."""

    heading: float
    weight: np.ndarray = field(default_factory=lambda: np.zeros(2))    # summed 1/variance per axis
    weighted: np.ndarray = field(default_factory=lambda: np.zeros(2))  # summed offset x weight
    measured: int = 0   # scans in which its corner held a look-alike of the column (or the column)
    open: int = 0       # scans that could not rule it out
    closed: int = 0     # scans that saw its corner's place empty

    def add(self, candidate: ColumnCandidate) -> None:
        weight = np.array(candidate.weight)
        self.weight += weight
        self.weighted += weight * np.array(candidate.offset)
        self.measured += 1

    @property
    def offset(self) -> np.ndarray:
        return self.weighted / np.maximum(self.weight, 1e-12)

    def exact(self) -> bool:
        return self.measured > 0 and is_exact(self.offset, self.weight, TRACKED_LIMIT)

    def consistent(self) -> bool:
        """Measured, and within the bound of where the column stands on both axes."""
        bound = EXACT_SIGMAS / np.sqrt(np.maximum(self.weight, 1e-12)) + WALLS_BIAS
        return self.measured > 0 and bool(np.all(np.abs(self.offset) <= bound))

    def ruled_out(self) -> bool:
        """Its corner seen empty in most scans, or its object measured off where the column stands."""
        if self.closed >= 2 and self.closed > self.open:
            return True
        return self.measured > 0 and not self.consistent()


class HeadingTracker:
    def __init__(self, max_jump: float = 0.17, confirm: int = 3):
        """`max_jump`: the most (rad) a heading may differ from the expected one;
        `confirm`: how many scans in a row must agree on a new heading to believe it."""
        self.max_jump = max_jump
        self.confirm = confirm
        self.heading: float | None = None   # the heading believed, after the last update
        self._candidate: float | None = None
        self._agreeing = 0
        self._evidence: list[_Evidence] = []
        self._forgotten: float | None = None  # the heading dropped (`forget`), turned with the car since
        self.agrees = False  # the column seen where the heading puts it, not contradicted since

    def update(self, result: Perception, turned: float = 0.0) -> Perception:
        """`result` of the latest scan, `turned` the car's rotation (rad, CCW) since the previous scan."""
        for attribute in ("heading", "_candidate", "_forgotten"):
            if getattr(self, attribute) is not None:
                setattr(self, attribute, float(wrap(getattr(self, attribute) + turned)))
        for evidence in self._evidence:  # offsets are from the walls: where the car stands does not matter
            evidence.heading = float(wrap(evidence.heading + turned))
        if result.status in ("walls_ambiguous", "no_column") and self.heading is None:
            self._candidate, self._agreeing = None, 0  # a first heading from the corners: scans in a row
            self._weigh(result)
            return result
        if result.status == "no_column" and self.heading is not None:
            self.agrees = False  # with the heading as its hint, the scan saw past the column's place
        if not result.ok or result.heading is None:  # ok means a heading
            return result
        # Off the heading dropped (`forget`) by as much as a jump, the corners alone must agree scan after
        # scan, as they did for a jump.
        from_dropped = 0.0 if self._forgotten is None else abs(float(wrap(result.heading - self._forgotten)))
        off = from_dropped > self.max_jump
        if from_dropped > np.pi / 4 and result.column_seen and not result.column_exact:
            # A heading is dropped when the walls put it off theirs (odometry, a turn misjudged): by
            # degrees, not by a quarter turn. A column seen in another corner than the dropped heading's is
            # a look-alike but for an exact fit: a bin 5.5 m off in a corner, one face 12 cm from where the
            # column would stand, was believed so, and the car planned a quarter turn off for 200 plans.
            return failed("no_column", result.points)
        must_agree = off or self._fits_elsewhere(result.heading)
        first = self.heading is None and (result.column_seen or not must_agree)
        if first or (self.heading is not None and abs(wrap(result.heading - self.heading)) <= self.max_jump):
            self.agrees = result.column_seen or (self.agrees and not first)
            self.heading, self._candidate, self._agreeing, self._evidence = result.heading, None, 0, []
            self._forgotten = None
            return result
        if (self.heading is not None and abs(wrap(result.heading - self.heading)) > np.pi / 4
                and not result.column_exact):
            # Another corner than the heading held: as after a heading dropped, a look-alike unless the
            # fit is exact. Three such scans, with scans that told nothing between them, turned a car
            # right to 1 cm by half a turn, and it drove 406 steps on it (furnished square, seed 5).
            self._candidate, self._agreeing = None, 0
            return failed("heading_jump", result.points)
        # A jump, or a first heading from the corners alone against another corner whose object fits
        # the column (a wall misfitted in one scan, a door's recess taken for it, has put the column
        # in the corner a bin stands in): believe it only when it comes back, scan after scan.
        if self._candidate is not None and abs(wrap(result.heading - self._candidate)) <= self.max_jump:
            self._agreeing += 1
        else:
            self._agreeing = 1
        self._candidate = result.heading
        if self._agreeing >= self.confirm:
            self.agrees = result.column_seen
            self.heading, self._candidate, self._agreeing, self._evidence = result.heading, None, 0, []
            self._forgotten = None
            return result
        return failed("heading_jump" if self.heading is not None else "no_column", result.points)

    def forget(self) -> None:
        """Drop the heading (the daemon no longer trusts it: driven blind too long, or the walls
        contradict it): the next scans tell north again, over scans as at the start."""
        self._forgotten = self.heading
        self.heading, self._candidate, self._agreeing, self._evidence = None, None, 0, []
        self.agrees = False

    @property
    def dropped(self) -> float | None:
        """The heading last dropped (`forget`), turned with the car since; None once one is believed."""
        return self._forgotten

    def _fits_elsewhere(self, heading: float) -> bool:
        """Whether, over the scans so far, a corner other than the one `heading` makes the column's
        holds an object that fits the column."""
        return any(abs(wrap(e.heading - heading)) > self.max_jump and e.consistent() and not e.ruled_out()
                   for e in self._evidence)

    def worth_a_look(self) -> float | None:
        """With no heading yet: the heading that makes the column's the corner whose object, fitting
        the column, was measured in the most scans (then the nearest fit), for a closer look at it
        (`decide.look_closer`); None if there is a heading, or no corner's object has been measured
        in `confirm` scans and fits.
        A far car cannot tell the column from a look-alike a few centimetres off however long it
        looks (at 7-8 m its faces come out 1-3 cm behind where they are); within about 1.5 m one
        scan can."""
        if self.heading is not None:
            return None
        fitting = [e for e in self._evidence if e.measured >= self.confirm and not e.ruled_out()]
        if not fitting:
            return None
        return max(fitting, key=lambda e: (e.measured, -float(np.hypot(*e.offset)))).heading

    def _weigh(self, result: Perception) -> None:
        """Add a scan that did not tell north to the evidence; believe a heading once it is the one
        way left (every other ruled out) and its corner's object, if measured, fits the column; or
        once its fit over the scans is exact and no other fits at all."""
        for heading, could_hold in result.quarters:
            evidence = self._find(heading)
            evidence.heading = heading
            evidence.open += could_hold
            evidence.closed += not could_hold
        for candidate in result.candidates:
            self._find(candidate.heading).add(candidate)
        left = [e for e in self._evidence if not e.ruled_out()]
        exact = [e for e in left if e.exact() and e.measured >= self.confirm]
        if len(exact) == 1 and not any(e.consistent() for e in left if e is not exact[0]):
            self._believe(exact[0])
        elif (len(left) == 1 and left[0].open >= self.confirm and left[0].consistent()
              and sum(e.closed >= 2 for e in self._evidence) == 3):
            self._believe(left[0])

    def _find(self, heading: float) -> _Evidence:
        for evidence in self._evidence:
            if abs(wrap(heading - evidence.heading)) <= self.max_jump:
                return evidence
        self._evidence.append(_Evidence(heading))
        return self._evidence[-1]

    def _believe(self, evidence: _Evidence) -> None:
        self.heading, self._evidence, self._forgotten = evidence.heading, [], None
