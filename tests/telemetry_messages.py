"""One message of every telemetry topic, shaped as the daemon publishes them (numpy where it has numpy)."""

from __future__ import annotations

import numpy as np


def messages(n: int = 360, bins: int = 90) -> dict[str, dict]:
    angle = np.linspace(np.pi, -np.pi, n, endpoint=False)
    theta = np.linspace(0.0, 2 * np.pi, bins, endpoint=False)
    return {
        "state": {"state": "moving", "reason": "step 3 of the plan", "step": 3, "t": 1_765_000_000.25},
        "scan": {"seq": 41, "start": 1_765_000_000.0, "end": 1_765_000_000.18, "angle": angle,
                 "distance": 1.0 + 0.5 * np.cos(angle), "quality": np.full(n, 15, dtype=np.int64)},
        "perception": {"status": "ok", "reason": "", "heading": np.float64(0.25), "column": [1.5, 2.0],
                       "neighbours": [{"x": 0.5, "y": -1.0, "range": 1.118, "bearing": -1.107, "yaw": 0.3,
                                       "points": np.int64(12)}],
                       "walls": [{"side": "north", "distance": 2.5, "points": 80},
                                 {"side": "east", "distance": 2.0, "points": 70}],
                       "points": 300},
        "pose": {"scan": 41, "known": True, "x": np.float64(-2.5), "y": -1.0, "heading": 0.25, "source": "column",
                 "target_index": 2, "place": [-2.4, -1.1], "places": [[-2.4, -1.1], [-3.9, -1.1]],
                 "neighbours": [{"x": -3.0, "y": -2.0, "kind": "seen"}, {"x": -3.9, "y": -1.1, "kind": "ghost"}],
                 "missing": 1},
        "view": {"psi": np.exp(-np.cos(theta)), "target": np.exp(-np.sin(theta)), "target_index": 2,
                 "cost": 0.75, "costs": [1.5, 0.9, 0.75]},
        "control": {"steering": 0.2, "speed": 0.4, "duration": 1.0, "direction": 0.5, "distance": 0.4,
                    "mode": "stepwise"},
        "health": {"lidar": "ok", "drive": "ok", "cycle_ms": 101.5, "latency_ms": 12.0, "cpu_temp_c": None,
                   "telemetry_dropped": 0, "lidar_discarded": {"resync": 1, "angle not below 360°": 2}},
    }
