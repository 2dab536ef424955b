"""Two dry-run cars recorded: the plain mcap reader finds the swarm in Foxglove's schemas, in one room frame,
and every revolution of the driving car."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from recordings import read, read_timed
from zenoh_helpers import free_endpoint

from carbot.shipped import scene_path
from carbot.world import load_scene

pytestmark = pytest.mark.slow  # real time, processes

CARS = {"car1": "a", "car2": "b"}  # carbot's name -> the scene's car it drives (both drive: a from afar, b a little)
FOXGLOVE = {"/tf": "foxglove.FrameTransform", "/lidar": "foxglove.PointCloud", "/swarm": "foxglove.SceneUpdate",
            "/room": "foxglove.SceneUpdate", "/log": "foxglove.Log"}


def _dry_run(tmp_path, car: str, scene_car: str, endpoint: str) -> subprocess.Popen:
    config = tmp_path / f"{car}.yaml"
    config.write_text(f"car: {car}\ndrive: {{throttle: {{arm_s: 0.2}}}}\ndry_run: {{car: {scene_car}}}\n"
                      f"telemetry: {{enabled: true, multicast: false, listen: ['{endpoint}']}}\n")
    return subprocess.Popen([sys.executable, "-m", "carbot.cli", "run", "--dry-run", "--keep-running",
                             "--config", str(config)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _moving(states: list[tuple[int, dict]], end: int) -> list[tuple[int, int]]:
    """The (from, to) log times while the state said moving."""
    spans = []
    for (t, state), (t_next, _) in zip(states, [*states[1:], (end, {})]):
        if state["state"] == "moving":
            spans.append((t, t_next))
    return spans


def test_a_recording_holds_the_swarm_in_foxglove_schemas_and_every_revolution(tmp_path):
    endpoints = {car: free_endpoint() for car in CARS}
    cars = [_dry_run(tmp_path, car, CARS[car], endpoints[car]) for car in CARS]
    recording = tmp_path / "swarm.mcap"
    try:
        connect = [arg for e in endpoints.values() for arg in ("--connect", e)]
        subprocess.run([sys.executable, "-m", "carbot.cli", "record", str(recording), "--duration", "20", *connect,
                        "--no-multicast"], check=True, capture_output=True, timeout=90)
    finally:
        for car in cars:
            car.terminate()
            car.wait(timeout=10)
    seen = read(recording)
    assert {topic: seen[topic][0] for topic in FOXGLOVE} == FOXGLOVE

    # Every car has its frame in the room, inside its walls (the origin is the column's centre); the
    # monitor's browser test checks positions against the simulation's truth.
    transforms = [t for t in seen["/tf"][1] if t.parent_frame_id == "room"]
    assert {t.child_frame_id for t in transforms} == set(CARS)
    scene = load_scene(scene_path("lab6x5_square", "<test>", "scene"))
    low, high = scene.room.min(axis=0) - scene.column_centre, scene.room.max(axis=0) - scene.column_centre
    at = np.array([(t.translation.x, t.translation.y) for t in transforms])
    assert (at > low).all() and (at < high).all()
    assert {(t.parent_frame_id, t.child_frame_id) for t in seen["/tf"][1] if t.parent_frame_id != "room"} == {
        (car, f"{car}/lidar") for car in CARS}

    # No point at the lidar: empty sectors are not written as range 0.
    for cloud in seen["/lidar"][1]:
        points = np.frombuffer(cloud.data, dtype="<f4").reshape(-1, 4)
        assert len(points) and np.hypot(points[:, 0], points[:, 1]).min() > 0.1

    # While car1 drives, the recording has >= 90 % of its lidar's revolutions (their seq numbers).
    timed = read_timed(recording)
    scans = [(t, scan["seq"]) for t, scan in timed["carbot/car1/scan"][1]]
    spans = _moving(timed["carbot/car1/state"][1], scans[-1][0])
    assert spans, "car1 never drove"
    revolutions = received = 0
    for start, end in spans:
        during = [seq for t, seq in scans if start <= t <= end]
        if len(during) >= 2:
            revolutions += max(during) - min(during) + 1
            received += len(set(during))
    assert revolutions >= 10 and received >= 0.9 * revolutions
