"""`carbot swarm`: N daemons in one simulated room, once or as a Monte Carlo table."""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from carbot.errors import UserError
from carbot.trials import cli as trials_cli

REVERSE = ("disabled", "direct", "double_tap")
MODES = ("stepwise", "continuous")  # controller.mode


def register(sub) -> None:
    p = sub.add_parser("swarm", help="several daemons, one simulated room, no communication",
                       description="Run one carbot daemon per car in one simulated room: each has its own lidar "
                                   "and drive and nothing else; the room is their only connection. Reports "
                                   "convergence on the ground truth, steps, time, body distances, collisions.")
    p.add_argument("--formation", default="square4", help="a shipped formation's name or a YAML file")
    p.add_argument("--cars", type=int, help="number of cars (default and only choice: one per place)")
    p.add_argument("--scene", help="the room (scene YAML or name; its cars and clutter are left out); "
                                   "default lab6x5 for square4, room10x8 otherwise")
    p.add_argument("--furniture", default="none", help="none: the room empty (the default); keep: the scene "
                   "file's clutter kept; random: furniture drawn from the seed (carbot/world/furniture.py); "
                   "trials: a comma-separated list, one column each")
    p.add_argument("--seed", type=int, default=0, help="seed of the start poses and the lidar noise")
    p.add_argument("--reverse", choices=REVERSE, default="double_tap", help="the ESC's reverse mode (default: the "
                   "daemon's default)")
    p.add_argument("--mode", choices=MODES, default="stepwise",
                   help="every car's controller.mode: stepwise (scan at rest, step, stop) or continuous (plan on "
                        "every scan while moving)")
    p.add_argument("--max-steps", type=int, default=200,
                   help="give up once a car has driven this many steps, or after 3 simulated seconds a step (both "
                        "modes)")
    p.add_argument("--hil", action="store_true", help="each daemon its own process against protocol fakes, "
                                                      "in real time")
    p.add_argument("--timeout", type=float, default=300.0, help="--hil: give up after this many seconds")
    p.add_argument("--arm-s", type=float, default=0.2, help="--hil: the ESC's arming wait (the default config's "
                                                             "2 s only slows the test)")
    p.add_argument("--json", action="store_true", help="print the result (or the table) as JSON")
    p.add_argument("--plot", metavar="FILE.png", help="draw the cars' trajectories in the room")
    p.add_argument("--trials", type=int, metavar="N", help="Monte Carlo: N random starts per cell")
    p.add_argument("--formations", default="square4,wedge7,t5", help="trials: comma-separated formations")
    p.add_argument("--reverse-list", default="double_tap,disabled", help="trials: reverse modes to compare")
    p.add_argument("--modes", help="trials: controller modes to compare, comma-separated (default: --mode)")
    trials_cli.add_arguments(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if args.max_steps < 1:
        raise UserError(f"--max-steps: expected a positive number, got {args.max_steps}")
    if args.plot:
        from carbot import extras

        extras.require("matplotlib", "--plot")
    if args.trials is not None:
        return _run_trials(args)
    from carbot.swarm.config import check_cars, write_config
    from carbot.swarm.world import room_for, swarm_scene

    with tempfile.TemporaryDirectory(prefix="carbot-swarm-") as tmp:
        config = Path(tmp) / "car.yaml"
        loaded = write_config(config, args.formation, args.reverse, args.arm_s if args.hil else None, args.mode)
        cars = check_cars(loaded, args.cars)
        scene = swarm_scene(args.scene or room_for(args.formation), cars, args.seed, args.furniture)
        if args.hil:
            from carbot.swarm.hil import run_hil_swarm

            result, trajectories = run_hil_swarm(scene, config, loaded, args.seed, args.timeout)
        else:
            from carbot.swarm.run import run_swarm

            result, trajectories = run_swarm(scene, config, args.max_steps, args.seed)
    if args.plot:
        from carbot.swarm.plot import plot_swarm

        plot_swarm(scene, trajectories, loaded.formation, result, args.plot)
    print(json.dumps(result.to_json(), indent=2) if args.json else result.summary())
    return 0 if result.converged else 1


def _run_trials(args: argparse.Namespace) -> int:
    from carbot.swarm.trials import format_table, run_trials
    from carbot.swarm.world import FURNITURE

    if args.trials < 1:
        raise UserError(f"--trials: expected a positive number, got {args.trials}")
    formations = [f.strip() for f in args.formations.split(",") if f.strip()]
    reverses = [r.strip() for r in args.reverse_list.split(",") if r.strip()]
    bad = [r for r in reverses if r not in REVERSE]
    if bad or not reverses or not formations:
        raise UserError(f"--formations / --reverse-list: expected comma-separated lists (reverse modes: "
                        f"{', '.join(REVERSE)})")
    modes = [m.strip() for m in (args.modes or args.mode).split(",") if m.strip()]
    if not modes or any(m not in MODES for m in modes):
        raise UserError(f"--modes: expected a comma-separated list of {', '.join(MODES)}, got {args.modes!r}")
    furniture = [f.strip() for f in args.furniture.split(",") if f.strip()]
    if not furniture or any(f not in FURNITURE for f in furniture):
        raise UserError(f"--furniture: expected a comma-separated list of {', '.join(FURNITURE)}")
    runner = trials_cli.runner(args)
    rows = run_trials(args.trials, formations, {"reverse": reverses, "mode": list(dict.fromkeys(modes)),
                                                "furniture": list(dict.fromkeys(furniture))}, args.max_steps, runner)
    print(json.dumps(rows, indent=2) if args.json else format_table(rows, args.max_steps))
    return 0
