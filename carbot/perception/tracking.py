"""Across scans: the column and the walls do not move, the heading changes only as the car turns.

A single scan already gives its answer (`perceive`); the tracker only
rejects the rare one whose heading jumps away from where the last ones put
it, plus what the car turned since (a wrong corner taken for the column
turns the heading by 90° or 180°). A new heading is believed once
`confirm` scans in a row agree on it, so one bad scan at the start cannot
lock the tracker out.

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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from carbot.angles import wrap
from carbot.perception.column import EXACT_SIGMAS, WALLS_BIAS, is_exact
from carbot.perception.result import ColumnCandidate, Perception, failed


@dataclass
class _Evidence:
    """One candidate corner's measurements over the scans so far (global frame its heading gives)."""

    heading: float
    weight: np.ndarray       # summed 1/variance per axis
    weighted: np.ndarray     # summed offset x weight
    scans: int = 0

    def add(self, candidate: ColumnCandidate) -> None:
        weight = np.array(candidate.weight)
        self.heading = candidate.heading
        self.weight += weight
        self.weighted += weight * np.array(candidate.offset)
        self.scans += 1

    @property
    def offset(self) -> np.ndarray:
        return self.weighted / np.maximum(self.weight, 1e-12)

    def exact(self) -> bool:
        return is_exact(self.offset, self.weight)

    def ruled_out(self) -> bool:
        """Measured off where the column stands: on some axis by more than the bound allows."""
        bound = EXACT_SIGMAS / np.sqrt(np.maximum(self.weight, 1e-12)) + WALLS_BIAS
        return bool(np.any((self.weight > 0) & (np.abs(self.offset) > bound)))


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

    def update(self, result: Perception, turned: float = 0.0) -> Perception:
        """`result` of the latest scan, `turned` the car's rotation (rad, CCW) since the previous scan."""
        for attribute in ("heading", "_candidate"):
            if getattr(self, attribute) is not None:
                setattr(self, attribute, float(wrap(getattr(self, attribute) + turned)))
        if turned:  # measured from elsewhere: start the evidence again
            self._evidence = []
        if result.status == "walls_ambiguous" and self.heading is None:
            self._weigh(result.candidates)
            return result
        if not result.ok or result.heading is None:  # ok means a heading
            return result
        self._evidence = []
        if self.heading is None or abs(wrap(result.heading - self.heading)) <= self.max_jump:
            self.heading, self._candidate, self._agreeing = result.heading, None, 0
            return result
        # A jump: believe it only when it comes back, scan after scan.
        if self._candidate is not None and abs(wrap(result.heading - self._candidate)) <= self.max_jump:
            self._agreeing += 1
        else:
            self._agreeing = 1
        self._candidate = result.heading
        if self._agreeing >= self.confirm:
            self.heading, self._candidate, self._agreeing = result.heading, None, 0
            return result
        return failed("heading_jump", result.points)

    def _weigh(self, candidates: tuple[ColumnCandidate, ...]) -> None:
        """Add an ambiguous scan's candidates to the evidence; believe the one exact candidate once
        every other is ruled out (a corner not seen this time keeps what earlier scans measured)."""
        for candidate in candidates:
            match = [e for e in self._evidence if abs(wrap(candidate.heading - e.heading)) <= self.max_jump]
            if match:
                match[0].add(candidate)
            else:
                evidence = _Evidence(candidate.heading, np.zeros(2), np.zeros(2))
                evidence.add(candidate)
                self._evidence.append(evidence)
        exact = [e for e in self._evidence if e.scans >= self.confirm and e.exact()]
        if len(exact) == 1 and all(e is exact[0] or e.ruled_out() for e in self._evidence):
            self.heading = exact[0].heading
            self._evidence = []
