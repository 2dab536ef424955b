"""The swarm in real time: every car's daemon its own process, against its own fake lidar and pigpiod.

A HilWorld holds all the cars; each daemon is started as on a car (`carbot
run --lidar PTY --pigpio HOST:PORT`), telemetry off, with nothing but its
config file and its two devices. What a daemon's controller is doing is read
from its log (its state changes and numbered steps), the rest from the
world's ground truth, as in the in-process swarm.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import carbot
from carbot.daemon.config import Loaded
from carbot.fakes.hil import HilWorld
from carbot.formation import shape_error
from carbot.swarm.run import SwarmResult, Trajectories, driven, truly_converged
from carbot.world import Scene

# where the carbot this process runs is (a checkout, an editable install or site-packages): the daemons run it
PACKAGE_PARENT = Path(carbot.__file__).resolve().parents[1]
POLL_S = 0.2
_STATE = re.compile(r"\bstate (\w+)")
_STEP = re.compile(r"\bstep (\d+): place")


def run_hil_swarm(scene: Scene, config: Path, loaded: Loaded, seed: int,
                  timeout: float) -> tuple[SwarmResult, Trajectories]:
    """Start a daemon per car of `scene` (each with `config`), wait until all are in place and the truth
    agrees, or `timeout` s; then stop them with SIGTERM, as systemd would."""
    names = scene.car_names
    with tempfile.TemporaryDirectory(prefix="carbot-swarm-") as tmp, HilWorld(scene) as world:
        cars = [world.add_car(name, loaded.config.drive, seed=seed * 1000 + k) for k, name in enumerate(names)]
        logs = [Path(tmp) / f"{name}.log" for name in names]
        path = [str(PACKAGE_PARENT), *filter(None, [os.environ.get("PYTHONPATH")])]
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(path))
        daemons = []
        try:
            for car, log in zip(cars, logs):
                with log.open("w") as out:
                    daemons.append(subprocess.Popen(
                        [sys.executable, "-m", "carbot.cli", "run", "--config", str(config), "--lidar", car.port,
                         "--pigpio", car.pigpio_address], env=env, stdout=out, stderr=subprocess.STDOUT))
            started = time.monotonic()
            converged, ended = False, "timeout"
            while time.monotonic() - started < timeout and all(d.poll() is None for d in daemons):
                states = [_last_state(log.read_text(errors="replace")) for log in logs]
                if all(s == "converged" for s in states):
                    truth = np.array([car.pose[:2] for car in cars])
                    if truly_converged(truth, loaded):
                        converged, ended = True, "converged"
                        break
                time.sleep(POLL_S)
            elapsed = time.monotonic() - started
            if not converged and any(d.poll() is not None for d in daemons):
                ended = "a daemon exited"
        finally:
            for daemon in daemons:
                daemon.terminate()
            for daemon in daemons:
                try:
                    daemon.wait(10)
                except subprocess.TimeoutExpired:
                    daemon.kill()
                    daemon.wait()
        truth = np.array([car.pose[:2] for car in cars])
        contacts = world.collisions()
        collisions = sum(contact.other in scene.cars for contact in contacts)
        texts = [log.read_text(errors="replace") for log in logs]
        steps = max((int(n) for text in texts for n in _STEP.findall(text)), default=0)
        in_place = sum(_last_state(text) == "converged" for text in texts)
        result = SwarmResult(loaded.formation.name, len(names), seed, converged, ended, steps, elapsed,
                             world.min_car_distance(), collisions, len(contacts) - collisions,
                             shape_error(truth, loaded.formation.positions), in_place,
                             loaded.config.controller.mode, max(driven(car.trajectory) for car in cars))
        return result, {car.name: car.trajectory for car in cars}


# States a controller passes through on every plan, whatever it then does; "stopping" is the stop
# we gave it, not its own.
_PASSING = {"scanning", "planning", "stopping"}


def _last_state(text: str) -> str | None:
    """The controller's latest state in a daemon's log, of those that say what it does: a car in its
    place goes scanning -> planning -> converged on every scan."""
    states = [s for s in _STATE.findall(text) if s not in _PASSING]
    return states[-1] if states else None
