"""`carbot replay IN.mcap`: a recorded run's scans through perception and the planner again, offline.

Each recorded scan the car planned with is perceived again with the config
given (the defaults otherwise), and compared with the perception the car
published for it (the other revolutions, published for watchers, are left
out and counted); the
planner then says what it would do with that perception alone (at rest, not
yet in place: the live run's tracker and memory of cars are not replayed).
With other settings (`--config`), the same run shows what they would change.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from carbot.errors import UserError


def register(sub) -> None:
    p = sub.add_parser("replay", help="run a recording's scans through perception and the planner again",
                       description=__doc__.splitlines()[0])
    p.add_argument("recording", metavar="IN.mcap", help="a file from `carbot record`")
    p.add_argument("--config", help="the car's config to replay with (default: built-in defaults)")
    p.add_argument("--car", help="only this car's scans (default: every car in the recording)")
    p.add_argument("--json", action="store_true", help="one JSON object per scan instead of a line of text")
    p.set_defaults(run=run)


def read_recording(path: str) -> dict[str, list[tuple[dict, dict | None]]]:
    """car -> its scans in recorded order, each with the perception published for it (None for
    the revolutions the car did not plan with). The daemon publishes every revolution as it
    comes, and with each plan a perception and then its pose, which names the scan perceived.
    (A recording without poses, from before: a perception belongs to the scan just before it.)"""
    from mcap.reader import make_reader

    cars: dict[str, list[list]] = {}
    numbered: dict[str, dict[int, list]] = {}
    pending: dict[str, dict] = {}
    posed: set[str] = set()
    try:
        with open(path, "rb") as f:
            for _, channel, message in make_reader(f).iter_messages(log_time_order=True):
                parts = channel.topic.split("/")
                if len(parts) != 3 or parts[2] not in ("scan", "perception", "pose"):
                    continue
                car, topic, data = parts[1], parts[2], json.loads(message.data)
                scans = cars.setdefault(car, [])
                if topic == "scan":
                    scans.append([data, None])
                    numbered.setdefault(car, {})[data["seq"]] = scans[-1]
                elif topic == "perception":
                    pending[car] = data
                    if car not in posed and scans and scans[-1][1] is None:
                        scans[-1][1] = data
                else:
                    if car not in posed:  # the first pose: pairing by the scans' numbers from now on
                        posed.add(car)
                        for scan in scans:
                            scan[1] = None
                    scan = numbered.get(car, {}).get(data["scan"])
                    if scan is not None and car in pending:
                        scan[1] = pending.pop(car)
    except OSError as exc:
        raise UserError(f"{path}: cannot read ({exc.strerror or exc})") from None
    except Exception as exc:  # mcap's own errors for a file that is not MCAP
        raise UserError(f"{path}: not an MCAP recording ({exc})") from None
    return {car: [(scan, live) for scan, live in scans] for car, scans in cars.items()}


def same_perception(a: dict, b: dict, tolerance: float = 1e-3) -> bool:
    """Equal status, and heading, column and neighbours within `tolerance` (recordings hold float32)."""
    if a["status"] != b["status"]:
        return False
    if (a["heading"] is None) != (b["heading"] is None) or len(a["neighbours"]) != len(b["neighbours"]):
        return False
    if a["heading"] is not None and abs(math.remainder(a["heading"] - b["heading"], math.tau)) > tolerance:
        return False
    if (a["column"] is None) != (b["column"] is None):
        return False
    pairs = [(a["column"], b["column"])] if a["column"] else []
    pairs += [((m["x"], m["y"]), (n["x"], n["y"])) for m, n in zip(a["neighbours"], b["neighbours"])]
    return all(math.dist(p, q) <= tolerance for p, q in pairs)


def run(args: argparse.Namespace) -> int:
    from carbot import extras
    from carbot.daemon.config import car_model, load_config
    from carbot.perception import perceive
    from carbot.perception.result import as_published
    from carbot.planner import PlanState, StepPlanner
    from carbot.telemetry.messages import perception_message

    extras.require("mcap", "carbot replay")
    loaded = load_config(args.config)
    cfg = loaded.config
    planner = StepPlanner(car_model(cfg, cfg.params, loaded.formation.targets(cfg.params)))
    cars = read_recording(args.recording)
    if args.car:
        if args.car not in cars:
            raise UserError(f"--car: no scans of {args.car!r} in {args.recording} (cars: {', '.join(cars) or 'none'})")
        cars = {args.car: cars[args.car]}
    total = same = unplanned = 0
    for car, scans in cars.items():
        for scan, live in scans:
            if live is None:
                unplanned += 1
                continue
            angle, distance = np.array(scan["angle"], dtype=float), np.array(scan["distance"], dtype=float)
            # The heading the car had picks among the corners the scan sees, as its tracked heading did
            # (trusted: the car took it, so where it had no return towards the column it trusted it).
            hint = live["heading"] if live["status"] == "ok" else None
            seen = as_published(perceive(angle, distance, np.array(scan["quality"]), cfg.perception,
                                         heading_hint=hint, hint_trusted=hint is not None))
            again = json.loads(json.dumps(perception_message(seen)))
            match = same_perception(again, live)
            total, same = total + 1, same + match
            plan = None
            if seen.ok:
                theta = angle + seen.heading
                returns = np.column_stack([distance * np.cos(theta), distance * np.sin(theta)])
                plan = planner.plan(seen, returns, PlanState())
            _show(args.json, car, scan["seq"], seen, plan, match)
    print(f"carbot replay: {total} scans, {same} perceived as in the live run"
          + (f" ({unplanned} revolutions the car did not plan with left out)" if unplanned else ""), flush=True)
    return 0


def _show(as_json: bool, car: str, seq: int, seen, plan, match: bool) -> None:
    step = plan.step if plan is not None else None
    if as_json:
        print(json.dumps({"car": car, "seq": seq, **seen.to_json(), "as_live": match,
                          "plan": None if plan is None else {
                              "kind": plan.kind, "target": plan.target, "cost": plan.cost,
                              "steering": None if step is None else step.steering,
                              "distance": None if step is None else step.distance}}))
        return
    what = seen.status if plan is None else f"place {plan.target}, D {plan.cost:.3f}: {plan.kind}" + (
        f" {step.distance:+.2f} m at {step.steering:+.2f} rad" if step is not None else "")
    print(f"{car} scan {seq}: {len(seen.neighbours)} cars, {what}{'' if match else '  (differs from the live run)'}")
