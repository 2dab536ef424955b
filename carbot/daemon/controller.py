"""The control loop of one car: scan at rest, perceive, plan, drive one step, settle, repeat.

Safety outranks the algorithm: whenever the lidar, the heading or pigpio is
lost, or an e-stop comes, the throttle goes to neutral first and the car
holds until the cause is gone. Every state is logged and published.
"""

from __future__ import annotations

import asyncio
import logging
import math
import random
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from carbot.angles import wrap
from carbot.daemon.config import Loaded, car_model
from carbot.daemon.ports import DrivePort, ScanPort
from carbot.drivers.drive import DriveError, DriveState, DriveUnavailable
from carbot.kinematics.geometry import Pose
from carbot.perception import HeadingTracker, Perception, perceive
from carbot.perception.result import as_published
from carbot.perception.room import locate
from carbot.planner import CarModel, Decision, Planner, PlanState, StepPlanner, look_closer, own_view
from carbot.planner.motion import AT_REST, Cruise, SpeedBound
from carbot.planner.neighbours import NeighbourMemory, moving
from carbot.planner.roommap import RoomMap
from carbot.sensors import Scan
from carbot.telemetry import NullTelemetry, TelemetrySink
from carbot.telemetry.messages import perception_message, pose_message, scan_message

log = logging.getLogger("carbot.daemon")

State = Literal["starting", "arming", "scanning", "planning", "moving", "settling", "converged", "holding",
                "stopping"]


WAIT_SCANS = 10  # scans (~1.8 s) a car waits at most for the cars near it to stand still: one step of theirs
# Scans in a row whose walls contradict the tracked heading before it is dropped: one wall misfitted
# (a box's face along it) gave one such scan, and a car whose heading was right told north again for
# 10 s (furnished T, seed 3); a heading truly off gives one every scan the column does not show.
HINT_OFF_SCANS = 3
LOOK_AFTER = 20  # plans (~3 s) with no heading before a car drives for a closer look at the column (`look_closer`)


class _Fault(Exception):
    """Something the car must stop and hold for; the message says what."""


@dataclass(frozen=True)
class Cycle:
    """What one control cycle saw and did, for telemetry and the dry run's summary."""

    t: float
    scan: Scan
    perceived: Perception   # what perception made of this scan alone (published, and what replay redoes)
    seen: Perception        # after the heading tracker and the memory of cars: what was planned with
    decision: Decision | None
    latency: float  # s from the scan's end to the step commanded (or the decision made)
    fresh: int = 0  # of seen.neighbours, the first `fresh` are in this scan (the rest remembered)


class Controller:
    def __init__(self, loaded: Loaded, lidar: ScanPort, drive: DrivePort,
                 telemetry: TelemetrySink | None = None, seed: int | None = None,
                 planner: Callable[[CarModel], Planner] = StepPlanner):
        """`seed`: of the waits before giving way (None: the system's entropy, as on a car); `planner`:
        makes the step planner for this car (again when parameters change by command)."""
        self.config = loaded.config
        self.lidar = lidar
        self.drive = drive
        self.telemetry = telemetry or NullTelemetry()
        self.params = self.config.params
        self._formation = loaded.formation
        self.targets = loaded.formation.targets(self.params)
        self._make_planner = planner
        self.car = car_model(self.config, self.params, self.targets)
        self.planner = planner(self.car)
        self.bicycle, self.footprint = self.car.bicycle, self.car.footprint
        self.tracker = HeadingTracker()
        self.memory = NeighbourMemory(len(loaded.formation) - 1, footprint=self.footprint,
                                      column_size=self.config.perception.column_size)
        self.room_map = self._new_room_map()
        self.state: State = "starting"
        self.reason = ""
        self.steps = 0
        self.speed = 0.0           # the double integrator's speed: the last step's
        self.in_place = False      # converged, holding in its place
        self.last_cycle: Cycle | None = None
        self.cycles: deque[tuple[float, float]] = deque(maxlen=10_000)  # (when, latency) of recent cycles
        self.progress = 0.0        # loop time of the last sign of life (the watchdog's food)
        self.listeners: list[Callable[[Controller], None]] = []  # called on every state change
        self.ready = asyncio.Event()  # armed, and the lidar has given a complete scan
        self._turned = 0.0  # rad the car turned since the last perception (for the heading tracker)
        self._driven_blind = math.inf  # s driven since a scan last showed the column (inf: lost)
        self._headless = 0  # plans in a row with no heading believed (never had one)
        self._hint_off = 0  # scans in a row whose walls contradict the tracked heading
        self._look_heading: float | None = None  # the heading the last closer look was driven in
        self._look_map: RoomMap | None = None  # what stood solid on the way, in that heading's frame
        self._random = random.Random(seed)
        self._blocked = 0  # plans in a row that found no step
        self._patience = self._random.randint(*self.config.controller.give_way_after)
        self._gist: tuple = ()
        self._health_sent = -float("inf")
        self._previous_cycle_t: float | None = None
        self._estop = asyncio.Event()   # latched by estop(), cleared by the loop once it held and a resume came
        self._resume = asyncio.Event()
        self._stopping: asyncio.Task | None = None  # estop()'s immediate neutral
        # Every revolution goes out as it comes, not only those planned with: a watcher sees the car
        # drive, not blind between two plans (the outbox thins them out if the link cannot keep up).
        if self.telemetry.enabled:
            lidar.listeners.append(lambda scan: self.telemetry.publish("scan", scan_message(scan)))

    # ---- commands ---------------------------------------------------------------

    def estop(self) -> None:
        """Stop now and hold until resume(); from telemetry or a signal, on the loop.

        The throttle goes to neutral at once, whatever the loop is doing (the step's watch or the
        continuous keepalive); the loop then holds. The stop stays latched until the loop has held
        for it: a resume that comes right behind it (the same wake-up) does not undo it unseen.
        """
        self._resume.clear()
        self._estop.set()
        if self.state != "starting" and (self._stopping is None or self._stopping.done()):
            self._stopping = asyncio.get_running_loop().create_task(self._neutral())
            self._stopping.add_done_callback(retrieve)

    def resume(self) -> None:
        """Drive on after an e-stop, once the loop has held for it (ignored when not stopped)."""
        if self._estop.is_set():
            self._resume.set()

    def set_params(self, params) -> None:
        """New algorithm parameters (a telemetry command), from the next plan on; the formation
        must still fit them (FormationError otherwise, and nothing changes)."""
        targets = self._formation.targets(params)
        self.params, self.targets = params, targets
        self.car = car_model(self.config, params, targets)
        self.planner = self._make_planner(self.car)
        log.info("parameters changed: %s", params)

    # ---- the loop -----------------------------------------------------------------

    async def run(self) -> None:
        self._beat()
        try:
            await self._arm()
            if self.config.controller.mode == "stepwise":
                await self._stepwise()
            else:
                await self._continuous()
        finally:
            self._set_state("stopping")
            await asyncio.shield(self._neutral())

    async def _arm(self) -> None:
        while True:
            self._set_state("arming")
            try:
                await self.drive.start()
                break
            except DriveUnavailable as exc:
                await self._hold(f"pigpio lost: {exc}")
                await asyncio.sleep(self.config.safety.retry_s)
        await self._scan(started_after=None)
        self.ready.set()

    async def _stepwise(self) -> None:
        rest_since = _now()
        at_rest: Perception | None = None  # the last plan's perception since the car came to rest
        waited = 0
        doubted = False  # a car in its place leaves it only when two scans in a row say so
        near = self._meeting_range()
        while True:
            self._beat()
            try:
                await self._check_faults()
                self._set_state("scanning")
                scan = await self._scan(started_after=rest_since)
                cycle = self._plan(scan)
                if cycle.decision is None:
                    raise _Fault(f"heading lost: {cycle.seen.status}")
                decision = cycle.decision
                before, at_rest = at_rest, cycle.seen
                if decision.kind == "converged":
                    self.in_place, self.speed, doubted = True, 0.0, False
                    self._set_state("converged", decision.reason)
                    continue
                if self.in_place and not doubted:
                    # One scan's misfit (two cars seen as one, say) would break up the formation.
                    doubted = True
                    self._set_state("holding", "out of its place? looking again")
                    continue
                self.in_place, doubted = False, False
                if decision.step is None:
                    self.speed = 0.0
                    self._set_state("holding", decision.reason)
                    continue
                if waited < WAIT_SCANS and (before is None or moving(before, cycle.seen, near)):
                    waited += 1
                    self._set_state("holding", "a car near it may be moving: looking again")
                    continue
                await self._step(decision, cycle.seen.heading)
                self._set_state("settling")
                await asyncio.sleep(self.config.controller.settle_s)
                rest_since, at_rest, waited = _now(), None, 0
            except _Fault as fault:
                await self._hold(str(fault))
                rest_since, at_rest = _now(), None

    def _meeting_range(self) -> float:
        """Before a step from rest the car looks twice, to see whether the cars near it stand still; a
        car this near (m), near enough to meet it within a step each, is waited for, a few scans at most."""
        return 2 * self.config.controller.max_step + self.config.safety.body_gap + self.config.perception.car_length

    async def _continuous(self) -> None:
        """Plan on every scan while moving. Each plan is driven until the next one is due at the
        latest, at a speed from which the car can still stop on the path the plan checked clear
        (`motion.Cruise`); the keepalive feeds the drive's deadman in between, and stops the car when a
        plan runs out with no other after it, or when anything that stops a step comes."""
        cruise = 0.0         # m/s commanded (negative: reversing)
        steering = 0.0
        until = -math.inf    # when the plan being driven runs out
        bound = SpeedBound(self.bicycle.config.time_constant)
        horizon = self.config.safety.max_scan_age_s  # no new scan for this long stops a moving car anyway
        rest_since: float | None = None  # after a whole step: the next scan starts once the car is at rest
        last_start: float | None = None  # the last scan's start, from which the turn since is counted
        steered = 0.0  # the steering held since then (the plan on that scan changes it only from its end)
        forward = 1.0  # the way the car last drove (1.0 forward, -1.0 back)
        at_rest: Perception | None = None  # the last plan's perception since the car came to rest (`_stepwise`)
        waited = 0
        near = self._meeting_range()

        async def stop() -> None:
            nonlocal cruise, until
            cruise, until = 0.0, -math.inf
            bound.command(_now(), 0.0)
            await self.drive.stop()

        async def keepalive() -> None:
            while True:
                if cruise != 0.0:
                    # The plan ran out (stopping on the path it checked was part of that check), or what
                    # stops a step came: an e-stop (its neutral must not be undone), a lidar fault, a
                    # scan older than max_scan_age_s.
                    if _now() >= until or self._motion_fault() is not None:
                        await stop()
                    else:
                        await self.drive.set_speed(cruise)
                refresh = self.config.drive.refresh_s
                await asyncio.sleep(refresh if cruise == 0.0 else max(0.0, min(refresh, until - _now())))

        feeder = asyncio.create_task(keepalive())
        try:
            while True:
                self._beat()
                try:
                    if feeder.done():
                        feeder.result()  # the keepalive's DriveUnavailable
                    await self._check_faults()
                    scan = await self._scan(started_after=rest_since)
                    rest_since = None
                    # The turn since the last scan, for the heading tracker: the steering held over the
                    # way the speed's lag drove (the commanded speed leads it).
                    if last_start is not None:
                        self._turned += (forward * math.tan(steered) * bound.distance(last_start, scan.start)
                                         / self.bicycle.config.wheelbase)
                    last_start, steered = scan.start, steering
                    if cruise != 0.0:
                        self._driven_blind += scan.end - scan.start
                    ahead = Cruise.ahead(bound, _now(), scan.start, self.config.controller.step_speed, horizon)
                    cycle = self._plan(scan, ahead.margin)
                    decision = cycle.decision
                    if decision is None:
                        raise _Fault(f"heading lost: {cycle.seen.status}")
                    step = decision.step
                    if decision.kind == "give_way" or decision.manoeuvre:
                        # Making room and a landing of two arcs are whole steps from rest, as stepwise drives
                        # them. A plan's worth of making room would be a few centimetres, and the car blocked
                        # again at once; a landing's two short arcs (forward, back: a shuffle sideways)
                        # planned anew on every scan would change from one to the next, and the car dither.
                        await stop()
                        if bound.at(_now()) >= AT_REST:
                            self._set_state("holding", f"stopping to drive a whole step: {decision.reason}")
                            continue
                        before, at_rest = at_rest, cycle.seen
                        if waited < WAIT_SCANS and (before is None or moving(before, cycle.seen, near)):
                            waited += 1
                            self._set_state("holding", "a car near it may be moving: looking again")
                            continue
                        await self._step(decision, cycle.seen.heading)  # counts its own turn
                        self._set_state("settling")
                        await asyncio.sleep(self.config.controller.settle_s)
                        rest_since, at_rest, waited, last_start = _now(), None, 0, None
                        continue
                    speed, duration = (0.0, 0.0) if step is None else ahead.drive(step.length, bound, _now(),
                                                                                    scan.start)
                    if speed == 0.0:
                        await stop()
                        self.speed = 0.0
                        self.in_place = decision.kind == "converged"
                        if step is not None:
                            self._set_state("holding", "slowing down: it could not stop within its step")
                        else:
                            self._set_state("converged" if self.in_place else "holding", decision.reason)
                        continue
                    if self._estop.is_set():  # came while planning
                        raise _Fault("e-stop")
                    if math.copysign(1.0, step.distance) != forward and bound.at(_now()) >= AT_REST:
                        # Its path was checked from where the scan saw it; a car still rolling the other
                        # way is not on it, so it stops first.
                        await stop()
                        self._set_state("holding", "stopping to change direction")
                        continue
                    forward = math.copysign(1.0, step.distance)
                    self.in_place, at_rest = False, None
                    steering = step.steering
                    await self.drive.steer(steering)
                    cruise, until = math.copysign(speed, step.distance), _now() + duration  # reverse too
                    bound.command(_now(), cruise)
                    await self.drive.set_speed(cruise)
                    self.speed = decision.speed
                    self._set_state("moving", decision.reason)
                except (_Fault, DriveUnavailable) as fault:
                    cruise, until, rest_since = 0.0, -math.inf, None
                    bound.command(_now(), 0.0)
                    if feeder.done():
                        retrieve(feeder)  # its DriveUnavailable is the fault held for here, or was
                        feeder = asyncio.create_task(keepalive())
                    await self._hold(str(fault))
        finally:
            feeder.cancel()
            feeder.add_done_callback(retrieve)

    # ---- one cycle ----------------------------------------------------------------

    def _plan(self, scan: Scan, margin: float = 0.0) -> Cycle:
        """Perceive and plan; `margin`: what a car in motion keeps beyond body_gap / 2 (motion.Cruise)."""
        self._set_state("planning")
        # One perception, which goes on past a hidden column (another car in front of it) by the walls
        # and the heading tracked so far; with no heading to go on (never had one, or blind too long),
        # by the three corners the scan sees empty, which tell the column's as well as seeing it would.
        hint = None
        if self.tracker.heading is not None and self._driven_blind <= self.config.safety.column_hidden_s:
            hint = wrap(self.tracker.heading + self._turned)
        elif self.tracker.heading is not None:
            # Not trusted any more: north is told again, over scans too (one scan may not tell it, and
            # a tracker still holding the old heading would not weigh them: a car held for good so).
            self.tracker.forget()
        # A scan with no return towards the column's place says nothing for or against the heading.
        # Stepwise, the car at rest waits for the next scan (0.16 s). In continuous mode a cycle without
        # a plan is a stop and the speed built up again, on every such scan (4 in 10 in the 10 x 8 m
        # room), so it goes on by a heading the column agrees with. (Stepwise too, the swarm of seven
        # formed in 34 of 40 trials against 37; trusted only while moving, the T's median time to form
        # on seeds 0-4 was 88 s against 46: docs/results.md.)
        trusted = self.config.controller.mode == "continuous" and self.tracker.agrees
        seen = perceive(scan.angle, scan.distance, scan.quality, self.config.perception,
                        heading_hint=hint, by_corners=hint is None, hint_trusted=trusted)
        raw = as_published(seen)
        if seen.ok and (seen.column_seen or hint is None):
            self._driven_blind = 0.0
        self._hint_off = self._hint_off + 1 if seen.status == "hint_off" else 0
        if self._hint_off >= HINT_OFF_SCANS:
            # The walls contradict the tracked heading scan after scan: it is off (a car standing still
            # would never correct it), so the next scans go by the corners until the column shows.
            self._driven_blind = math.inf
        had_heading = self.tracker.heading is not None
        seen = self.tracker.update(seen, self._turned)
        if not had_heading and self.tracker.heading is not None:
            self._driven_blind = 0.0  # believed from the column's fit over scans: the next ones' hint
        self._turned = 0.0
        decision = None
        fresh = len(seen.neighbours)
        self._headless = 0 if self.tracker.heading is not None else self._headless + 1
        if seen.ok:
            self._look_map = self._look_heading = None  # north known: the look's map is done with
            # Furniture out first (it stands where no ray has passed, cars move in), then the cars
            # the scan shows hidden back in, a car known before a thing unconfirmed.
            seen = self.room_map.update(seen, scan.angle, scan.distance, _now())
            seen = self.memory.update(seen, scan.angle, scan.distance, _now(), self.room_map.unconfirmed,
                                      self.room_map.left_out)
            fresh = len(seen.neighbours) - self.memory.added
            # And what stood still in earlier scans: a thin leg this scan missed is still there.
            returns = np.vstack([_returns(scan, seen.heading), self.room_map.solid()])
            decision = self.planner.plan(seen, returns, PlanState(self.speed, self.in_place,
                                                                  give_way=self._blocked >= self._patience,
                                                                  margin=margin))
            self._note_blocked(decision.kind == "blocked")
        elif self._headless >= LOOK_AFTER and (look := self.tracker.worth_a_look()) is not None:
            # North not known for a while, a corner's object measured like the column: drive for a
            # closer look at it, in the frame that heading gives.
            looked = perceive(scan.angle, scan.distance, scan.quality, self.config.perception, heading_hint=look)
            if looked.ok and looked.column is not None:
                # A car one scan misses is kept (a car looking closer stepped towards one it had seen the
                # scan before, to 7 cm: furnished T, seed 18). Not sorted by the room map, every thing seen
                # is kept; a look in another corner than the last moves the column, and the memory is cleared.
                seen = self.memory.update(looked, scan.angle, scan.distance, _now(), None)
                fresh = len(seen.neighbours) - self.memory.added
                # Thin legs a scan misses stay solid on the way too, in a map of that corner's frame (a
                # car drove into a chair's leg looking closer without it); another corner, another map.
                # The corner of the heading dropped is the room map's own frame, and its map already holds
                # the legs (a fresh one did not, and a car touched a chair's leg: furnished T, seed 3).
                if (self._look_map is None or self._look_heading is None
                        or abs(wrap(look - self._look_heading)) > math.pi / 4):
                    dropped = self.tracker.dropped
                    same_frame = dropped is not None and abs(wrap(look - dropped)) <= math.pi / 4
                    self._look_map = self.room_map if same_frame else self._new_room_map()
                self._look_heading = look
                self._look_map.update(seen, scan.angle, scan.distance, _now())
                returns = np.vstack([_returns(scan, seen.heading), self._look_map.solid(), self._look_map.hit_before()])
                decision = look_closer(seen, returns, self.car,
                                       PlanState(self.speed, give_way=self._blocked >= self._patience, margin=margin))
                self._note_blocked(decision.kind == "blocked")
        cycle = Cycle(_now(), scan, raw, seen, decision, _now() - scan.end, fresh)
        self.cycles.append((cycle.t, cycle.latency))
        self._publish(cycle)
        self.last_cycle = cycle
        # Every step, and every change of what the car does; not the same "holding" every scan.
        gist = (seen.status, decision and decision.kind, decision and decision.reason)
        if gist != self._gist or (decision is not None and decision.step is not None):
            for line in _describe(self.steps, cycle):
                log.info("%s", line)
            self._gist = gist
        return cycle

    def _new_room_map(self) -> RoomMap:
        perception = self.config.perception
        return RoomMap(len(self._formation) - 1, self.footprint.length, self.footprint.width,
                       (perception.column_from_east, perception.column_from_north))

    def _note_blocked(self, blocked: bool) -> None:
        """Count plans blocked in a row; once the car drives again, draw how many it waits next time.
        A random wait: two cars blocking each other alike do not give way alike."""
        if blocked:
            self._blocked += 1
        else:
            self._blocked = 0
            self._patience = self._random.randint(*self.config.controller.give_way_after)

    async def _step(self, decision: Decision, heading: float) -> None:
        """Drive the decision's step; stop at once if the lidar goes quiet or an e-stop comes."""
        step = decision.step
        speed = math.copysign(self.config.controller.step_speed, step.distance)
        duration = min(step.length / abs(speed), self.config.safety.max_step_s)
        self.speed = decision.speed
        self._set_state("moving", decision.reason)
        self.telemetry.publish("control", {"steering": step.steering, "speed": speed, "duration": duration,
                                           "direction": step.direction, "distance": step.distance,
                                           "mode": decision.kind})
        motion = asyncio.ensure_future(self.drive.drive_step(step.steering, speed, duration))
        motion.add_done_callback(retrieve)  # a step cut short may still fail after the loop has moved on
        deadline = _now() + duration + self.config.safety.retry_s
        try:
            while True:
                done, _ = await asyncio.wait({motion}, timeout=0.02)
                if done:
                    motion.result()  # DriveUnavailable: pigpio lost mid-step
                    break
                problem = self._motion_fault() or (_now() > deadline and "the drive does not end its step")
                if problem:
                    await self._neutral()
                    await asyncio.gather(motion, return_exceptions=True)
                    raise _Fault(problem)
        except DriveUnavailable as exc:
            raise _Fault(f"pigpio lost: {exc}") from None
        except BaseException:
            self.memory.forget()  # a step cut short: where the car stands is not known
            self._driven_blind = math.inf  # nor which way it faces, without the column
            if not motion.done():
                await asyncio.shield(self._neutral())
            raise
        self.steps += 1
        self._driven_blind += duration
        end = self.bicycle.advance(Pose(0.0, 0.0, heading), step.steering, step.distance)
        self.memory.moved((end.x, end.y))
        self._turned += wrap(end.yaw - heading)

    def _motion_fault(self) -> str | None:
        if self._estop.is_set():
            return "e-stop"
        latest = self.lidar.latest
        age = math.inf if latest is None else _now() - latest.end
        if self.lidar.state != "ok" or age > self.config.safety.max_scan_age_s:
            return f"lidar lost (state {self.lidar.state}, last scan {age:.2f} s ago)"
        return None

    # ---- faults -------------------------------------------------------------------

    async def _check_faults(self) -> None:
        if self._estop.is_set():
            await self._hold("e-stop")
            while not self._resume.is_set():
                self._beat()
                await _wait(self._resume, self.config.safety.retry_s)
            self._estop.clear()
            self._resume.clear()
        if self.drive.state in (DriveState.PIGPIO_LOST, DriveState.DISCONNECTED):
            await self._recover_drive()

    async def _recover_drive(self) -> None:
        while True:
            try:
                await self.drive.start()
                return
            except DriveUnavailable as exc:
                await self._hold(f"pigpio lost: {exc}")
                self._beat()
                await asyncio.sleep(self.config.safety.retry_s)

    async def _scan(self, started_after: float | None) -> Scan:
        """The next complete scan (started after `started_after`); holds while the lidar is lost."""
        # asyncio.timeout, not wait_for: on Python 3.11 wait_for drops a cancel (SIGTERM) that comes
        # as the scan arrives (CPython gh-86296), and the car would drive on.
        while True:
            self._beat()
            if self.lidar.state != "ok":
                await self._hold(f"lidar lost (state {self.lidar.state})")
                try:
                    async with asyncio.timeout(self.config.safety.retry_s):
                        await self.lidar.wait_state("ok")
                except TimeoutError:
                    continue
                self._set_state("scanning")
            try:
                async with asyncio.timeout(self.config.safety.retry_s):
                    return await self.lidar.next_scan(started_after=started_after)
            except TimeoutError:
                continue

    async def _hold(self, reason: str) -> None:
        await self._neutral()
        self.speed = 0.0
        self._set_state("holding", reason)

    async def _neutral(self) -> None:
        try:
            await self.drive.stop()
        except DriveError:
            pass  # pigpiod is gone: the motion script's deadman has put the throttle at neutral

    # ---- reporting ----------------------------------------------------------------

    def _beat(self) -> None:
        self.progress = _now()

    def _set_state(self, state: State, reason: str = "") -> None:
        if (state, reason) == (self.state, self.reason):
            return
        self.state, self.reason = state, reason
        log.info("state %s%s", state, f" ({reason})" if reason else "")
        self.telemetry.publish("state", {"state": state, "reason": reason, "step": self.steps, "t": _now()})
        for listener in self.listeners:
            listener(self)

    def _publish(self, cycle: Cycle) -> None:
        if not self.telemetry.enabled:  # the messages (a view, the room frame) are ~5 % of a cycle
            return
        publish = self.telemetry.publish
        publish("perception", perception_message(cycle.perceived))
        decision = cycle.decision
        target = None if decision is None else decision.target
        publish("pose", pose_message(
            cycle.scan.seq, locate(cycle.seen, self.config.perception), len(self.targets) - 1,
            None if decision is None else decision.relative, cycle.fresh, len(cycle.seen.neighbours) - cycle.fresh,
            target, None if target is None else self.targets.places[target]))
        psi = None if decision is None or decision.target is None else own_view(decision, self.params)
        if psi is not None:
            publish("view", {"psi": psi, "target": self.targets.views[decision.target],
                             "target_index": decision.target, "cost": decision.cost, "costs": decision.costs})
        if self.last_cycle is None or cycle.t - self._health_sent >= 1.0:
            self._health_sent = cycle.t
            previous = self._previous_cycle_t
            publish("health", {"lidar": self.lidar.state, "drive": self.drive.state.value,
                               "cycle_ms": 0.0 if previous is None else (cycle.t - previous) * 1000.0,
                               "latency_ms": cycle.latency * 1000.0, "cpu_temp_c": cpu_temperature(),
                               "lidar_discarded": dict(self.lidar.discarded),
                               "belief": None if self.room_map.belief is None else self.room_map.belief.to_json()})
        self._previous_cycle_t = cycle.t


def cpu_temperature() -> float | None:
    """The SoC's temperature (°C) where Linux tells it (a Pi does), else None."""
    try:
        with open("/sys/class/thermal/thermal_zone0/temp") as f:
            return int(f.read().strip()) / 1000.0
    except (OSError, ValueError):
        return None


def _returns(scan: Scan, heading: float) -> np.ndarray:
    """The scan's points relative to the car, in the global frame `heading` gives (m)."""
    angle = scan.angle + heading
    return np.column_stack([scan.distance * np.cos(angle), scan.distance * np.sin(angle)])


def _describe(steps: int, cycle: Cycle) -> list[str]:
    """The cycle in words: what the car saw, and what it does about it."""
    seen, decision = cycle.seen, cycle.decision
    if not seen.ok:
        return [f"{seen.status}: {seen.reason}"]
    cars = ", ".join(f"({n.x:+.2f}, {n.y:+.2f})" for n in seen.neighbours) or "none"
    saw = f"heading {np.degrees(seen.heading):.0f}°, {len(seen.neighbours)} cars at {cars}"
    cost = "-" if decision.cost is None else f"{decision.cost:.3f}"
    if decision.step is None:
        return [saw, f"place {decision.target}, D {cost}: {decision.kind}, {decision.reason}"]
    step = decision.step
    why = decision.reason if decision.predicted_cost is None else \
        f"place {decision.target}, D {cost} -> {decision.predicted_cost:.3f}"  # none while looking for north
    return [saw, f"step {steps + 1}: {why}: {step.distance:+.2f} m at steering {step.steering:+.2f} rad, towards "
                 f"{np.degrees(step.direction):.0f}°"]


def retrieve(task: asyncio.Future) -> None:
    """Retrieve a finished task's exception (as a done callback too), so that asyncio never reports it
    as never retrieved: whoever needs it has handled it already (a lost drive is held for)."""
    if task.done() and not task.cancelled():
        exc = task.exception()
        if exc is not None and not isinstance(exc, DriveError):
            log.warning("a background task failed: %r", exc)


def _now() -> float:
    return asyncio.get_running_loop().time()


async def _wait(event: asyncio.Event, timeout: float) -> None:
    try:
        async with asyncio.timeout(timeout):
            await event.wait()
    except TimeoutError:
        pass
