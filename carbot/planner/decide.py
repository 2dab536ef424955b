"""One perception in, the step this car drives out: the paper's planner on a car.

The target is chosen as in the formation library (`assign`), and the
paper's own agent is run from here with the others assumed still: its rule
(10) and speed law (11), step after step until it stops, find the goal, the
point where this car's view is nearest the target's. A car cannot move in
any direction, so it then drives towards that goal as a car can: of the arcs
across its steering lock (the paper's angular limit, ±0.35 rad), forward and,
where the ESC allows, backwards, the clear one that leaves the shortest way
left to the goal (a full-lock turn, then straight: `motion.reach`). A car
facing away from its goal so turns round; the speed law (its change per step
limited as in the double integrator (12)) sets the length of the straight
part. Near its goal, where that way would loop round the turning circle, the
car lands instead: one or two short arcs, forward and back (a shuffle
sideways), that end on the goal.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Literal

import numpy as np

from carbot.formation import Assignment, Params, Plan, Targets, assign, plan_step, radial_speed
from carbot.formation.view import CollisionError, costs_of_configurations, view
from carbot.kinematics.bicycle import Bicycle, BicycleConfig
from carbot.kinematics.geometry import in_frames
from carbot.perception import Perception
from carbot.planner.config import ControllerConfig, SafetyConfig
from carbot.planner.hidden import with_hidden
from carbot.planner.motion import REVERSE_PENALTY, Arcs, CarStep, Footprint, arcs, cornered, obstructions, paths, reach

Kind = Literal["step", "give_way", "converged", "blocked"]

GOAL_ITERATIONS = 30   # the paper's agent converges in 4-13 steps from a random start (docs/results.md)
GOAL_PRECISION = 0.005  # m: a step of the paper's agent shorter than this ends the search for the goal
GOAL_TOLERANCE = 0.03   # m: a car this near its goal has landed (D grows as the square: ~0.02 here)
LANDING_LONGEST = 0.3   # m: the longest arc of a landing; a car farther off drives towards its goal first
LANDING_FRACTIONS = (1.0, 5 / 6, 4 / 6, 3 / 6, 2 / 6, 1 / 6, 1 / 12)  # of it: 0.3 m down to 2.5 cm
# In continuous mode a landing's single arc is driven as planned, replanned every scan on the way, so
# its length should end on the goal, not on one of a step's few lengths: 1.25 cm apart (`_approach`).
LANDING_FRACTIONS_CONTINUOUS = tuple(k / 24 for k in range(24, 0, -1))
LANDING_CELL = 0.005  # m: the cells in which where two arcs end is tabled (`_two_arc_landings`)
# m: what a step costs beyond its length (settling, a scan: about a second); a landing in one step
# beats a shorter pair, and the first of a pair does most of the way.
STEP_OVERHEAD = 0.3
ROUND = 3.0  # a way this many times the distance to the goal loops round the turning circle (`_landing`)
SETTLE_DISTANCE = 0.05  # m: a car in its place this far from its goal settles in (`_settling`)
FIRST_CHECKED = 8  # steps whose clearance is checked first (best first); then four times as many, and so on
# m: the cars seen, about their centroid, each at most this far from where they were when the search for the
# goal last started from the car, for the next to start at the last goal. The fits of cars standing still
# scatter so by 2 cm (median) to 5 cm (p99) as seen from a car driving round them (tools/bench_daemon.py).
STILL = 0.05
GIVE_WAY_NEAR = 1.0  # m: returns this near are what a car giving way makes room from, as from the cars
# A closer look at the column, with north not yet known (`look_closer`): one scan tells it from a bin or a
# box a few centimetres off only within about 1.5 m (perception's exact fit), seeing both its faces.
LOOK_DISTANCE = 1.2  # m from it, on its diagonal into the room: where a look is taken from
LOOK_NEAR = 1.4      # m: a car this near it has looked


@dataclass(frozen=True)
class Decision:
    kind: Kind
    target: int | None          # the place this car goes for
    cost: float | None          # D to it now
    predicted_cost: float | None  # D after the step, the others assumed still
    speed: float                # the speed law's speed for this step (m/s): the double integrator's state
    step: CarStep | None
    reason: str                 # why, in words
    relative: np.ndarray        # the neighbours planned with (M x 2, global frame)
    costs: np.ndarray | None = None  # D to every target
    goal: np.ndarray | None = None   # where the paper's agent stops (`_goal`; relative, global frame), if sought
    goal_cars: np.ndarray | None = None  # the cars seen (relative) when the search for `goal` last started from the car
    manoeuvre: bool = False          # the step is the first of a landing's shuffle: driven whole, from rest


@dataclass(frozen=True)
class CarModel:
    """What the planner knows of this car and its task: fixed for a run."""

    targets: Targets
    params: Params
    controller: ControllerConfig
    safety: SafetyConfig
    footprint: Footprint  # the cars' outline
    bicycle: Bicycle
    reverse: bool         # the ESC reverses
    column_size: float    # the reference column's side (m)


@dataclass(frozen=True)
class PlanState:
    """What carries over from one plan to the next."""

    speed: float = 0.0       # the last step's speed (m/s): the double integrator's state
    converged: bool = False  # the car was holding in its place
    give_way: bool = False   # it has been blocked long enough to make room
    margin: float = 0.0      # m kept beyond body_gap / 2 from the dividing lines: a car in motion (motion.Cruise)


Clear = Callable[[list[CarStep]], list["str | None"]]  # what each step would come too close to (None: clear)


@dataclass(frozen=True)
class _Plan:
    """One plan's facts, shared by its parts."""

    car: CarModel
    seen: Perception
    rel: np.ndarray  # the neighbours planned with, hidden ones included (global frame)
    heading: float
    clear: Clear
    chosen: Assignment | None  # the place chosen for `rel`, and every target's D (None: no formation, `look_closer`)
    returns: np.ndarray  # the scan's points and what stood solid (relative, global frame)
    warm: tuple[np.ndarray, np.ndarray] | None = None  # where the search for the goal may start, its goal_cars

    def usable(self, steps: Arcs) -> Arcs:
        return steps.where(_away_from_cars(steps.ends, self.rel, self.car.params))

    def in_order(self, steps: Arcs, order) -> Iterator[tuple[CarStep, str | None]]:
        """The steps `order` lists (indices, best first), each with what it would come too close to
        (`clear`), checked a few at a time: a loop over them stops at the first clear one, mostly
        among the first few, and the many behind it are never made nor checked. A step's verdict
        does not depend on the others checked with it."""
        start, size = 0, FIRST_CHECKED
        while start < len(order):
            few = [steps.step(k) for k in order[start:start + size]]
            yield from zip(few, self.clear(few))
            start, size = start + size, 4 * size


def decide(seen: Perception, returns: np.ndarray, car: CarModel, state: PlanState,
           last: Decision | None = None) -> Decision:
    """The step for this perception (which must be ok). `returns`: the scan's points (relative,
    global frame). `last`: this car's previous decision, whose goal the search for the goal may
    start from (`_warm_goal`)."""
    rel = np.array([(n.x, n.y) for n in seen.neighbours], dtype=float).reshape(-1, 2)
    rel = with_hidden(rel, seen, car.targets, car.params, car.footprint, car.column_size)
    try:
        chosen = assign(rel, car.targets, car.params)
    except CollisionError:
        return Decision("blocked", None, None, None, 0.0, None, "a car within r_d: no view", rel)
    heading = float(seen.heading or 0.0)  # an ok perception has one
    plan = _Plan(car, seen, rel, heading, _clear(seen, returns, car, state), chosen, returns, _warm_goal(last, rel))
    decision = _decide(plan, chosen.target, float(chosen.costs[chosen.target]), state)
    if state.give_way and decision.kind == "blocked":
        decision = _give_way(plan, decision)
    return dataclasses.replace(decision, costs=chosen.costs)


def look_closer(seen: Perception, returns: np.ndarray, car: CarModel, state: PlanState) -> Decision:
    """A step towards a closer look at the corner `seen` takes for the column's, while north is not
    known (its heading is the tracker's `worth_a_look`, not believed): to LOOK_DISTANCE from that
    corner's object on the diagonal into the room, where one scan tells the column from a look-alike.
    Driving needs no north: the walls, the returns and the cars are where they are in any of the four
    frames the walls allow, and the step is checked as every other."""
    rel = np.array([(n.x, n.y) for n in seen.neighbours], dtype=float).reshape(-1, 2)
    column = np.asarray(seen.column, dtype=float)
    goal = column - LOOK_DISTANCE * np.array([1.0, 1.0]) / math.sqrt(2.0)  # the column's corner is the north-east
    if np.hypot(*column) < LOOK_NEAR or np.hypot(*goal) < car.controller.min_step:
        return Decision("blocked", None, None, None, 0.0, None, "close enough to the column for a look at it", rel)
    heading = float(seen.heading or 0.0)
    plan = _Plan(car, seen, rel, heading, _clear(seen, returns, car, state), None, returns)
    way = float(reach(np.array([[0.0, 0.0, heading]]), goal, car.bicycle.tightest_circle(), car.reverse)[0])
    wanted = min(car.params.speed, state.speed + car.params.accel_limit)
    found = _step_towards(plan, goal, min(car.controller.max_step, way), way)
    if isinstance(found, str):
        blocked = Decision("blocked", None, None, None, 0.0, None, f"looking closer at the column: {found}", rel)
        return _give_way(plan, blocked) if state.give_way else blocked
    step, reason, manoeuvre = found
    return Decision("step", None, None, None, wanted, step, f"looking closer at the column: {reason}", rel,
                    manoeuvre=manoeuvre)


def _clear(seen: Perception, returns: np.ndarray, car: CarModel, state: PlanState) -> Clear:
    """What each step would come too close to, from this perception and these returns."""
    heading = float(seen.heading or 0.0)
    # A car in motion keeps its margin on its side of every dividing line: the buffer grows by two.
    safety = car.safety if not state.margin else dataclasses.replace(car.safety,
                                                                     body_gap=car.safety.body_gap + 2 * state.margin)

    def clear(steps: list[CarStep]) -> list[str | None]:
        if not steps:
            return []
        why = obstructions(paths(car.bicycle, heading, steps), seen, returns, safety, car.footprint)
        if not car.reverse:
            stuck = cornered(car.bicycle, np.array([step.end for step in steps]), seen, car.safety, car.footprint)
            why = [w or ("a corner with no way on" if s else None) for w, s in zip(why, stuck)]
        return why

    return clear


def _decide(plan: _Plan, target: int, cost: float, state: PlanState) -> Decision:
    """The decision once the place is chosen (`decide` adds every target's D to it)."""
    car, rel = plan.car, plan.rel
    params, controller = car.params, car.controller
    # Hysteresis: a car in its place stays there until its cost clearly rises again, or only
    # settles into it (below).
    threshold = params.delta * (controller.resume_factor if state.converged else 1.0)
    if cost < params.delta:  # in its place: its goal is where it stands, and the next search may start there
        return Decision("converged", target, cost, cost, 0.0, None, f"D < {params.delta:g}", rel, goal=np.zeros(2),
                        goal_cars=rel)
    start = plan.warm[0] if plan.warm is not None else None
    assert plan.chosen is not None  # a formation's plan (`decide`) has its place chosen
    goal, warm = _goal(rel, car.targets, params, plan.chosen, start)
    # The goal goes with the decision: the next plan's search for it may start there.
    return dataclasses.replace(_towards(plan, goal, target, cost, state, threshold), goal=goal,
                               goal_cars=plan.warm[1] if warm and plan.warm is not None else rel)


def _towards(plan: _Plan, goal: np.ndarray, target: int, cost: float, state: PlanState,
             threshold: float) -> Decision:
    """The decision once the goal is found: hold or settle in, or the step towards it."""
    car, rel, heading = plan.car, plan.rel, plan.heading
    params, controller = car.params, car.controller
    holding = cost < threshold  # only a car in its place: otherwise the threshold is delta
    radius = car.bicycle.tightest_circle()
    way = float(reach(np.array([[0.0, 0.0, heading]]), goal, radius, car.reverse)[0])  # left to the goal (m)
    if holding:
        return _settling(plan, goal, cost, threshold, target, way)
    if np.hypot(*goal) < controller.min_step:
        return Decision("blocked", target, cost, cost, 0.0, None, "no move lowers D: waiting for the others", rel)

    # The speed law (11) sets the straight part of the way; a detour (turning round) is driven at
    # the longest step.
    wanted = min(radial_speed(cost, params), state.speed + params.accel_limit)
    length = min(max(wanted * params.step_time, way - float(np.hypot(*goal))), controller.max_step, way)
    if length < controller.min_step:
        return Decision("blocked", target, cost, cost, wanted, None, "the speed law asks for no step", rel)

    found = _step_towards(plan, goal, length, way)
    if isinstance(found, str):
        return Decision("blocked", target, cost, cost, 0.0, None, found, rel)
    step, reason, manoeuvre = found
    predicted = costs_of_configurations(rel[None] - (step.end.x, step.end.y), car.targets.views[target], params)
    return Decision("step", target, cost, float(predicted[0]), wanted * min(1.0, step.length / length),
                    step, reason, rel, manoeuvre=manoeuvre)


def _step_towards(plan: _Plan, goal: np.ndarray, length: float, way: float) -> tuple[CarStep, str, bool] | str:
    """The landing on `goal`, or else the clear step of at most `length` (m) that leaves the least way
    to it (`way`: left now), with why and whether it is the first of a shuffle; or why there is none."""
    car = plan.car
    landing = _landing(plan, goal, way)
    if landing is not None:
        return landing, f"landing on its goal {np.hypot(*goal):.2f} m away", _manoeuvre(landing, goal)
    candidates = plan.usable(arcs(car.bicycle, plan.heading, length, car.reverse))
    if not len(candidates):
        return "boxed in by cars"
    left = reach(candidates.ends, goal, car.bicycle.tightest_circle(), car.reverse)
    blocked = "no step brings it nearer its goal"
    nearer = np.argsort(left)
    nearer = nearer[left[nearer] < way - car.controller.min_step / 2]
    for step, why in plan.in_order(candidates, nearer):
        if why is None:
            return step, f"towards its goal {way:.2f} m away", False
        blocked = f"the steps towards its goal are blocked by {why}"
    return blocked


def _settling(plan: _Plan, goal: np.ndarray, cost: float, threshold: float, target: int, way: float) -> Decision:
    """A car in its place with D between delta and the hysteresis' threshold holds, unless its goal
    is SETTLE_DISTANCE off, far more than perception's scatter moves it (~1 cm), its D there is
    below delta, and a landing ends there: then it settles in. Held in that band, a car a few
    centimetres off would leave the formation stuck short of it."""
    rel, params = plan.rel, plan.car.params
    held = Decision("converged", target, cost, cost, 0.0, None, f"D < {threshold:g}", rel)
    if np.hypot(*goal) < SETTLE_DISTANCE:
        return held
    there = float(costs_of_configurations(rel[None] - goal, plan.car.targets.views[target], params)[0])
    if there >= params.delta:
        return held
    landing = _landing(plan, goal, way)
    if landing is None:
        return held
    return Decision("step", target, cost, there, 0.0, landing, f"settling into its place {np.hypot(*goal):.2f} m off",
                    rel, manoeuvre=_manoeuvre(landing, goal))


def _manoeuvre(landing: CarStep, goal: np.ndarray) -> bool:
    """Whether a landing's first arc is the first of a shuffle, not an arc `_approach` would drive."""
    return not _on_the_way(np.hypot(landing.end.x - goal[0], landing.end.y - goal[1]), goal)


def _on_the_way(off, goal: np.ndarray):
    """Whether arcs that end `off` (m) from the goal end on it or halve the distance to it."""
    return (off <= GOAL_TOLERANCE) | (off < np.hypot(*goal) / 2)


def _away_from_cars(ends: np.ndarray, rel: np.ndarray, params: Params) -> np.ndarray:
    """Which steps, by where they end (K x 3), end farther than r_d from every car (the view is not
    defined nearer)."""
    if not len(rel):
        return np.ones(len(ends), dtype=bool)
    to_cars = np.hypot(rel[:, 0] - ends[:, :1], rel[:, 1] - ends[:, 1:2])  # K x cars
    # The nearest car column by column: numpy's reduction along rows this short costs several times as much.
    return functools.reduce(np.minimum, to_cars.T) > params.r_d * 1.01


def _landing(plan: _Plan, goal: np.ndarray, way: float) -> CarStep | None:
    """Near its goal a car does not drive round its turning circle: the first of one, two or three
    short arcs (forward, back, or some of each: a shuffle sideways, a three-point turn) that end
    within GOAL_TOLERANCE of the goal, the shortest (reversing counted REVERSE_PENALTY longer, every
    arc STEP_OVERHEAD more) that is clear and shorter than the way round (`way`); None if there is
    none. Three arcs are sought only where one or two do not land and the way loops round the turning
    circle (a goal close behind or beside), their first at least half the longest."""
    bicycle, reverse = plan.car.bicycle, plan.car.reverse
    cfg = bicycle.config
    # The body's centre moves at most an arc's length plus its swing round the rear axle.
    farthest = LANDING_LONGEST * (1.0 + cfg.rear_axle * math.tan(cfg.max_steering) / cfg.wheelbase)
    if np.hypot(*goal) > 3 * farthest + GOAL_TOLERANCE:
        return None  # beyond three arcs' reach
    if plan.car.controller.mode == "continuous":
        step = _approach(plan, goal, way)
        if step is not None:
            return step
    first = plan.usable(arcs(bicycle, plan.heading, LANDING_LONGEST, reverse, fractions=LANDING_FRACTIONS))
    if not len(first):
        return None
    cost = STEP_OVERHEAD + _driven(first.distance)
    off = np.hypot(first.ends[:, 0] - goal[0], first.ends[:, 1] - goal[1])
    best = cost + np.where(off <= GOAL_TOLERANCE, 0.0, STEP_OVERHEAD + _second_arc(first.ends, goal, plan.car))
    step = _shortest_clear(plan, first, best, way)
    if step is not None:
        return step
    if way < ROUND * np.hypot(*goal):
        return None  # the way is no loop round the turning circle: while the others move (and the goal
        # with them), driving towards the goal is what gets there, not three-point turns
    # The first of three arcs does a good part of the way: a short one, from about where two nearly
    # land, would end where they nearly land again once the goal has moved with the others, for good.
    # And the first arcs just checked are not checked again.
    three = cost + STEP_OVERHEAD + _two_arcs(first.ends, goal, _two_arc_landings(cfg, reverse))
    worth = (np.abs(first.distance) >= LANDING_LONGEST / 2) & (best >= way + STEP_OVERHEAD)
    return _shortest_clear(plan, first, np.where(worth, three, np.inf), way)


def _shortest_clear(plan: _Plan, steps: Arcs, cost: np.ndarray, way: float) -> CarStep | None:
    """The clear step of least `cost` (m: what it and the way on from its end cost), if it costs
    less than driving the way round (`way`) as one step."""
    order = np.argsort(cost, kind="stable")
    order = order[cost[order] < way + STEP_OVERHEAD]
    for step, why in plan.in_order(steps, order):
        if why is None:
            return step
    return None


def _approach(plan: _Plan, goal: np.ndarray, way: float) -> CarStep | None:
    """Continuous mode: a car in motion need not stop between two arcs. The clear arc that ends on
    the goal or halves the distance to it, the shortest way (its length, reversing counted longer,
    and what is left after it); the next plan goes on from where it ends. None: only a shuffle lands."""
    candidates = plan.usable(arcs(plan.car.bicycle, plan.heading, LANDING_LONGEST, plan.car.reverse,
                                  fractions=LANDING_FRACTIONS_CONTINUOUS))
    off = np.hypot(candidates.ends[:, 0] - goal[0], candidates.ends[:, 1] - goal[1])
    lands = off <= GOAL_TOLERANCE
    best = STEP_OVERHEAD + _driven(candidates.distance) + np.where(lands, 0.0, off)
    return _shortest_clear(plan, candidates, np.where(_on_the_way(off, goal), best, np.inf), way)


def _second_arc(ends: np.ndarray, goal: np.ndarray, car: CarModel) -> np.ndarray:
    """For first arcs that end at `ends` (K x 3), the shortest second arc (as `_driven` counts it)
    that ends within GOAL_TOLERANCE of the goal; inf where none does."""
    offsets, second, span = _second_arcs(car.bicycle.config, car.reverse)              # J x 3, J
    # Only a first arc that ends within a second's span of the goal can land with two: the pairs
    # of the others are not worked out (their ends would all miss it; 1e-9 m: rounding).
    rows = np.flatnonzero(np.hypot(ends[:, 0] - goal[0], ends[:, 1] - goal[1]) <= span + GOAL_TOLERANCE + 1e-9)
    near = ends[rows]
    c, s = np.cos(near[:, 2]), np.sin(near[:, 2])
    # Nor are all the pairs of these: in a first arc's end frame, where the second arcs end at `offsets`
    # (sorted by x), the goal lies at x = u, and only the second arcs that end within GOAL_TOLERANCE of
    # that (1e-9 m: rounding) can land. Those pairs are tested as the rest would have been, one by one.
    u = c * (goal[0] - near[:, 0]) + s * (goal[1] - near[:, 1])
    lo = np.searchsorted(offsets[:, 0], u - GOAL_TOLERANCE - 1e-9)
    count = np.searchsorted(offsets[:, 0], u + GOAL_TOLERANCE + 1e-9, side="right") - lo
    pair = np.repeat(np.arange(len(rows)), count)                                     # a pair's row in `near`
    j = np.arange(len(pair)) - np.repeat(np.cumsum(count) - count - lo, count)       # and its second arc
    x = near[pair, 0] + c[pair] * offsets[j, 0] - s[pair] * offsets[j, 1]
    y = near[pair, 1] + s[pair] * offsets[j, 0] + c[pair] * offsets[j, 1]
    lands = np.hypot(x - goal[0], y - goal[1]) <= GOAL_TOLERANCE
    shortest = np.full(len(ends), np.inf)  # a sum's order is its terms'
    np.minimum.at(shortest, rows[pair[lands]], second[j[lands]])
    return shortest


@functools.lru_cache(maxsize=8)
def _second_arcs(config: BicycleConfig, reverse: bool) -> tuple[np.ndarray, np.ndarray, float]:
    """A landing's second arcs, in the car's own frame: where each ends (J x 3, sorted by x), its
    length as `_driven` counts it (J), and the farthest any ends from its start (m). The same for
    every plan of a car: made once."""
    second = arcs(Bicycle(config), 0.0, LANDING_LONGEST, reverse, fractions=LANDING_FRACTIONS)
    by_x = np.argsort(second.ends[:, 0], kind="stable")
    offsets, driven = second.ends[by_x], _driven(second.distance)[by_x]
    offsets.setflags(write=False)
    driven.setflags(write=False)
    return offsets, driven, float(np.hypot(offsets[:, 0], offsets[:, 1]).max())


def _two_arcs(ends: np.ndarray, goal: np.ndarray, landings: np.ndarray) -> np.ndarray:
    """For first arcs that end at `ends` (K x 3), the shortest two arcs after each that end within
    GOAL_TOLERANCE of the goal, as `_two_arc_landings` tables them; inf where none do."""
    centre = len(landings) // 2
    c, s = np.cos(ends[:, 2]), np.sin(ends[:, 2])
    dx, dy = goal[0] - ends[:, 0], goal[1] - ends[:, 1]
    i = np.rint((c * dx + s * dy) / LANDING_CELL).astype(int) + centre  # the goal's cell in each end's frame
    j = np.rint((c * dy - s * dx) / LANDING_CELL).astype(int) + centre
    inside = (i >= 0) & (i < len(landings)) & (j >= 0) & (j < len(landings))
    shortest = np.full(len(ends), np.inf)
    shortest[inside] = landings[i[inside], j[inside]]
    return shortest


@functools.lru_cache(maxsize=8)
def _two_arc_landings(config: BicycleConfig, reverse: bool) -> np.ndarray:
    """Where two of a landing's arcs take a car, as a table: for every cell (LANDING_CELL square, in
    the frame of the car where they start, the start in the middle cell), the least the two cost
    (`_driven`, STEP_OVERHEAD between them) of those that end within GOAL_TOLERANCE of every point
    of it; inf where none does. J² pairs looked up in one cell, not searched: made once per car."""
    offsets, driven, span = _second_arcs(config, reverse)
    pairs = in_frames(offsets, offsets)  # J x J x 2: a second arc's end from the first's start
    x, y = pairs[..., 0], pairs[..., 1]
    cost = driven[:, None] + STEP_OVERHEAD + driven[None, :]
    centre = math.ceil((2 * span + GOAL_TOLERANCE) / LANDING_CELL)
    ending = np.full((2 * centre + 1,) * 2, np.inf)  # the least of the pairs that end in each cell
    np.minimum.at(ending, (np.rint(x / LANDING_CELL).astype(int) + centre,
                           np.rint(y / LANDING_CELL).astype(int) + centre), cost)
    # Every point of a cell is within GOAL_TOLERANCE of every point of the cells whose centres are
    # GOAL_TOLERANCE less a cell's diagonal from its centre.
    near = (GOAL_TOLERANCE - LANDING_CELL * math.sqrt(2)) / LANDING_CELL
    k = math.floor(near)
    padded = np.pad(ending, k, constant_values=np.inf)
    landings = np.full_like(ending, np.inf)
    for di in range(-k, k + 1):
        for dj in range(-k, k + 1):
            if math.hypot(di, dj) <= near:
                np.minimum(landings, padded[k + di:k + di + len(ending), k + dj:k + dj + len(ending)], out=landings)
    landings.setflags(write=False)
    return landings


def _driven(distance: np.ndarray) -> np.ndarray:
    """Each step's length (by its `distance`), reversing counted REVERSE_PENALTY longer (as `reach` counts it)."""
    return np.abs(distance) * np.where(distance < 0, REVERSE_PENALTY, 1.0)


def _give_way(plan: _Plan, blocked: Decision) -> Decision:
    """A car blocked for a while (by another, or in a spot where nothing it can do helps) makes
    room: the clear step of half the longest that leaves it farthest from the nearest car. The
    others' view of it changes, and so does theirs of the way."""
    car, seen = plan.car, plan.seen
    candidates = arcs(car.bicycle, plan.heading, car.controller.max_step / 2, car.reverse)
    ends = candidates.ends
    room = np.full(len(candidates), np.inf)
    if seen.neighbours:
        cars = np.array([(n.x, n.y, n.yaw) for n in seen.neighbours])
        room = car.footprint.gaps(ends, cars).min(axis=1)
    # And from what the lidar sees near that is no car: a person waiting for the car to move, who it
    # waits for (furnished square, seed 19: for 140 s, give-way steps of 3 cm away from the cars).
    near = plan.returns[np.hypot(plan.returns[:, 0], plan.returns[:, 1]) < GIVE_WAY_NEAR]
    near = near[car.footprint.distance(near, np.array([[0.0, 0.0, plan.heading]]))[0] > 0]  # not its own body's
    if len(near):
        room = np.minimum(room, car.footprint.distance(near, ends).min(axis=1))
    room = np.where(np.isfinite(room), room, 0.0)
    for step, why in plan.in_order(candidates, np.argsort(-room)):
        if why is None:
            return dataclasses.replace(blocked, kind="give_way", step=step, reason=f"giving way ({blocked.reason})")
    return blocked


def _goal(rel: np.ndarray, targets: Targets, params: Params, chosen: Assignment,
          warm: np.ndarray | None = None) -> tuple[np.ndarray, bool]:
    """Where the paper's agent would go with the others still: its rule (10) and speed law (11)
    followed from here until it stops (a point agent moves in any direction; the car then drives
    there as it can). Relative, global frame (m). `chosen`: `assign` of `rel`, the first step's.

    `warm`: where the last plan's agent stopped (`_warm_goal`). The search starts there instead
    when that place has the same target and a D no higher than here: a descent from here would
    end at such a place, and mostly at that very one, a few steps on (its first step there is
    then mostly the last). Otherwise it starts here. Also: whether it started at `warm`."""
    if warm is not None:
        first = _agent_step(rel, warm, targets, params)
        if (first is not None and first.target == chosen.target and first.cost is not None
                and first.cost <= chosen.costs[chosen.target]):
            return _descend(rel, warm, first, targets, params), True
    first = _agent_step(rel, np.zeros(2), targets, params, chosen)
    return (np.zeros(2) if first is None else _descend(rel, np.zeros(2), first, targets, params)), False


def _agent_step(rel: np.ndarray, at: np.ndarray, targets: Targets, params: Params,
                chosen: Assignment | None = None) -> Plan | None:
    """The paper's agent's step from `at` (relative to this car); None where it has no view."""
    try:
        return plan_step(rel - at, targets, params, "single", sensing_radius=targets.sensing_radius, chosen=chosen,
                         shortest=GOAL_PRECISION)  # a step that short ends the search (`_descend`)
    except CollisionError:
        return None


def _descend(rel: np.ndarray, goal: np.ndarray, plan: Plan, targets: Targets, params: Params) -> np.ndarray:
    """From `goal`, whose step is `plan`, the agent's steps until one is shorter than GOAL_PRECISION."""
    for _ in range(GOAL_ITERATIONS):
        if plan.mode != "move" or plan.speed * plan.step_time < GOAL_PRECISION:
            break
        goal = goal + plan.displacement
        next_plan = _agent_step(rel, goal, targets, params)
        if next_plan is None:
            break
        plan = next_plan
    return goal


def _warm_goal(last: Decision | None, rel: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The last decision's goal where it is now, and its goal_cars: it is a place among the cars, so it
    moves with their centroid (this car's own motion since then drops out). None if there was no goal,
    the cars seen are not as many, or they have moved among themselves (more than STILL) since the
    search last started from the car: where the others move, the basin the last goal lies in may have
    gone, and the search from the car follows them (starting warm there, a swarm of seven formed
    ~1.7x slower in the trials: docs/daemon.md)."""
    if last is None or last.goal is None or last.goal_cars is None or not len(rel):
        return None
    if last.relative.shape != rel.shape or last.goal_cars.shape != rel.shape:
        return None
    now, then = rel - rel.mean(axis=0), last.goal_cars - last.goal_cars.mean(axis=0)
    moved = np.hypot(now[:, None, 0] - then[:, 0], now[:, None, 1] - then[:, 1]).min(axis=1)  # to the nearest then
    if moved.max() > STILL:
        return None
    return last.goal + rel.mean(axis=0) - last.relative.mean(axis=0), last.goal_cars


def own_view(decision: Decision, params: Params) -> np.ndarray | None:
    """The view psi this decision was planned on (for telemetry); None with a neighbour within r_d."""
    try:
        return view(decision.relative, params)
    except CollisionError:
        return None
