"""The in-process swarm: N carbot services on one simulated clock, one SimWorld between them.

Each car has its own config, lidar, drive, controller and service, exactly
as `carbot run` builds them on a car; the only thing they have in common is
the room they move in. What came of it is measured on the world's ground
truth: Definition 2.3 on the true cost matrix, the shape error, and the
distances between the car bodies, sampled every SAMPLE_S of simulated time.
"""

from __future__ import annotations

import asyncio
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from carbot.daemon.config import Loaded, load_config
from carbot.daemon.notify import Notifier
from carbot.daemon.service import Service
from carbot.fakes.hil import Clearances
from carbot.formation import CollisionError, converged, cost_matrix, shape_error, view
from carbot.kinematics.geometry import contains, edges, point_segment_distances
from carbot.sim import virtual_time
from carbot.sim.car import SimDrive, SimLidar, SimWorld
from carbot.telemetry import NullTelemetry
from carbot.world import Scene

SAMPLE_S = 0.05  # s between body-distance samples: 2.5 cm of travel at the default step speed
# Simulated seconds a run may last per step of max_steps (a step, settling and a few scans take
# ~2 s): the budget of both modes, as a continuous car drives no steps, and cars that hold for good
# would otherwise never reach max_steps.
STEP_BUDGET_S = 3.0
# With no car moving for this long, the swarm is deadlocked: the world stands still, and so do the
# scans the cars decide on (but for the lidar's noise), so giving up early changes no verdict.
STALL_S = 30.0
MOVED = 0.01  # m on the ground truth: a car that drove farther than this has moved (perception's scatter ~1 cm)


@dataclass(frozen=True)
class SwarmResult:
    formation: str
    cars: int
    seed: int
    converged: bool            # every controller in place at once, and the formation on the truth then
    ended: str                 # why the run ended: converged, max_steps, stalled (no car moved), timeout
    steps: int                 # the most steps any car drove (a continuous car steps only to give way)
    sim_time: float            # s of simulated (or, with --hil, real) time
    min_body_distance: float   # m, the least distance between two car bodies during the run
    collisions: int            # times two car outlines began to overlap or touch
    fixed_contacts: int        # times a car touched a wall or the column
    shape_error: float         # m, at the end
    in_place: int              # cars whose controller was in place at the end
    mode: str = "stepwise"     # the controllers' mode (controller.mode)
    distance: float = 0.0      # m, the farthest any car drove (its body's centre, on the ground truth)
    people_contacts: int = 0   # samples in which a car touched a person's leg (people move: sampled, not exact)

    @property
    def time_to_form(self) -> float | None:
        """s until the formation formed (simulated, or real with --hil); None if it did not."""
        return self.sim_time if self.converged else None

    def summary(self) -> str:
        verdict = "converged" if self.converged else f"did not converge ({self.ended})"
        steps = f"{self.steps} steps, " if self.mode == "stepwise" else ""
        return (f"{self.formation}, {self.cars} cars, seed {self.seed}, {self.mode}: {verdict} after {steps}"
                f"{self.sim_time:.1f} s, {self.distance:.2f} m driven at most; shape error {self.shape_error:.3f} m; "
                f"closest bodies {self.min_body_distance:.3f} m; collisions {self.collisions}; contacts with the "
                f"room, the column and furniture {self.fixed_contacts}, with people {self.people_contacts}; "
                f"{self.in_place}/{self.cars} cars in place")

    def to_json(self) -> dict:
        return {**asdict(self), "time_to_form": self.time_to_form}


def driven(trajectory: list[tuple[float, float, float, float]]) -> float:
    """How far (m) the body's centre went along a trajectory of (t, x, y, yaw)."""
    xy = np.array([(x, y) for _, x, y, _ in trajectory]).reshape(-1, 2)
    return float(np.hypot(*np.diff(xy, axis=0).T).sum())


def positions(scene: Scene) -> np.ndarray:
    return np.array([scene.pose(name)[:2] for name in scene.car_names])


SHAPE_TOLERANCE = 0.10  # m: the shape error a formed formation may have, as `carbot sim` counts success


def truly_converged(positions: np.ndarray, loaded: Loaded) -> bool:
    """The formation on the cars' true positions: Definition 2.3 on each car's true view of all the
    others, within the band a car in its place holds in (resume_factor x delta: perception's
    centimetres move a view's D about delta), and the shape within SHAPE_TOLERANCE."""
    params = loaded.config.params
    try:
        views = np.stack([view(np.delete(positions, i, axis=0) - positions[i], params)
                          for i in range(len(positions))])
    except CollisionError:  # two cars within r_d: no views, certainly no formation
        return False
    band = params.delta * loaded.config.controller.resume_factor
    return (converged(cost_matrix(views, loaded.formation.targets(params).views, params), band)
            and shape_error(positions, loaded.formation.positions) <= SHAPE_TOLERANCE)


Trajectories = dict[str, list[tuple[float, float, float, float]]]  # car -> (t, x, y, yaw)


def run_swarm(scene: Scene, config: str | Path, max_steps: int, seed: int) -> tuple[SwarmResult, Trajectories]:
    """Run the swarm on the simulated clock; every car loads `config` for itself."""
    cars = [load_config(config) for _ in scene.car_names]
    world = SimWorld(scene, cars[0].config.vehicle)
    result = virtual_time.run(_swarm(world, cars, max_steps, seed))
    return result, {name: world.trajectory(name) for name in scene.car_names}


async def _swarm(world: SimWorld, cars: list[Loaded], max_steps: int, seed: int) -> SwarmResult:
    scene, loop = world.scene, asyncio.get_running_loop()
    names = scene.car_names
    services = [Service(loaded, SimLidar(world, name, loaded.config.lidar, seed=seed * 1000 + k),
                        SimDrive(world, name, loaded.config.drive), NullTelemetry(), Notifier(None),
                        seed=seed * 1000 + k)
                for k, (name, loaded) in enumerate(zip(names, cars))]
    controllers = [s.controller for s in services]
    done = asyncio.Event()
    ended: list[str] = []

    def check(_changed) -> None:
        if done.is_set():
            return
        if all(c.in_place for c in controllers):
            world.advance()
            if truly_converged(positions(scene), cars[0]):
                ended.append("converged")
                done.set()
        elif max(c.steps for c in controllers) >= max_steps:
            ended.append("max_steps")
            done.set()

    for c in controllers:
        c.listeners.append(check)
    clearances = Clearances(scene, loop.time())
    people_contacts = [0]

    async def sample() -> None:
        while True:
            world.advance()
            clearances.update(loop.time(), names)
            people_contacts[0] += touching_people(scene)
            await asyncio.sleep(SAMPLE_S)

    started = loop.time()
    tasks = [asyncio.ensure_future(s.run(signals=False)) for s in services] + [asyncio.ensure_future(sample())]
    try:
        ended.append(await _watch(done, world, tasks, started, max_steps * STEP_BUDGET_S))
    finally:
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
    world.advance()
    clearances.update(loop.time(), names)
    contacts = clearances.contacts
    collisions = sum(contact.other in scene.cars for contact in contacts)
    return SwarmResult(cars[0].formation.name, len(names), seed, ended[0] == "converged", ended[0],
                       max(c.steps for c in controllers), loop.time() - started, clearances.closest_cars(),
                       collisions, len(contacts) - collisions,
                       shape_error(positions(scene), cars[0].formation.positions),
                       sum(c.in_place for c in controllers), cars[0].config.controller.mode,
                       max(driven(world.trajectory(name)) for name in names), people_contacts[0])


def touching_people(scene: Scene) -> int:
    """How many (car, leg) pairs touch now: people walk, so Clearances (fixed solids) does not see them."""
    legs = scene.legs()
    if not legs:
        return 0
    centres = np.array([c for _, c, _ in legs])
    radii = np.array([r for _, _, r in legs])
    touching = 0
    for name in scene.car_names:
        outline = scene.outline(name)
        starts, vectors = edges(outline)
        gap = point_segment_distances(centres, starts, vectors).min(axis=1) - radii
        touching += int(np.count_nonzero((gap <= 0) | contains(outline, centres)))
    return touching


async def _watch(done: asyncio.Event, world: SimWorld, tasks, started: float, limit: float) -> str:
    """Wait for `done`; end the run as "stalled" when no car has moved MOVED (on the ground truth) for
    STALL_S, or at `limit` s. A car's service that fails raises its exception here: a crashed daemon
    is a bug, not a verdict."""
    loop = asyncio.get_running_loop()
    since = started
    world.advance()
    anchors = positions(world.scene)  # where the cars were when one last moved
    while not done.is_set():
        for task in tasks:
            if task.done():
                task.result()
        now = loop.time()
        world.advance()
        here = positions(world.scene)
        if np.hypot(*(here - anchors).T).max() > MOVED:
            anchors, since = here, now
        if now - since > STALL_S:
            return "stalled"
        if now - started > limit:
            return "timeout"
        try:
            async with asyncio.timeout(1.0):
                await done.wait()
        except TimeoutError:
            pass
    return "done"  # check() said why
