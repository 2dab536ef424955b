"""Benchmark of perception: one scan of a room with 7 other cars and clutter -> heading and neighbours.

    python tools/bench_perception.py [--scene room10x8] [--car a] [--samples 360 1500] [--repeats 300]

Prints the median time of `perceive` on one revolution of each size (the
scan is made once by the world's A1M8 model; only perception is timed; the
first revolution, by seed, in which the whole pipeline runs to status ok,
so that the car fits are timed too; with the true heading as its hint, as
the daemon passes the heading tracked: alone, one scan of a room with seven
cars seldom tells north, `walls_ambiguous`):
wall-clock time, and the process's CPU time, which other jobs sharing the
machine's cores disturb less.
"""

from __future__ import annotations

import argparse
import functools
import statistics
import time

import numpy as np

from carbot.config import load
from carbot.perception import perceive
from carbot.world import A1M8, A1M8Config, ground_truth, load_scene


def median_seconds(run, repeats: int) -> tuple[float, float]:
    """Median wall-clock and CPU seconds of one run."""
    run()  # warm-up
    wall, cpu = [], []
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        run()
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return statistics.median(wall), statistics.median(cpu)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="room10x8", help="a shipped scene's name or a YAML file")
    parser.add_argument("--car", default="a", help="the sensing car")
    parser.add_argument("--samples", type=int, nargs="+", default=[360, 1500], help="samples per revolution")
    parser.add_argument("--repeats", type=int, default=300)
    args = parser.parse_args()

    scene = load_scene(args.scene)
    hint = ground_truth(scene, args.car).heading
    for samples in args.samples:
        # A revolution of exactly `samples` samples: the rate that gives them, no rate wander.
        rate = A1M8Config().sample_rate_hz / samples
        sensor = A1M8(load(A1M8Config, {"rate_hz": rate, "rate_jitter": 0.0}, source="bench"))
        for seed in range(100):
            raw = sensor.revolution(scene, args.car, np.random.default_rng(seed))
            angle, distance = sensor.config.body_frame(raw.angle_deg, raw.distance_mm)
            result = perceive(angle, distance, raw.quality, heading_hint=hint)
            if result.ok:
                break
        wall, cpu = median_seconds(functools.partial(perceive, angle, distance, raw.quality, heading_hint=hint),
                                   args.repeats)
        print(f"{args.scene}, {len(scene.car_names)} cars, {len(raw)} samples: median {wall * 1e3:.2f} ms "
              f"per scan (CPU {cpu * 1e3:.2f} ms); seed {seed}, status {result.status}, "
              f"{len(result.neighbours)} neighbours")


if __name__ == "__main__":
    main()
