"""`carbot sim`: run one scenario, or a Monte Carlo table over random starts."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace

from carbot.config import ConfigError
from carbot.trials import cli as trials_cli


def register(sub) -> None:
    p = sub.add_parser("sim", help="simulate point agents running the formation algorithm",
                       description="Simulate point agents running the formation algorithm.")
    p.add_argument("scenario", nargs="?",
                   help="a shipped scenario (wedge, t5) or a YAML file; defaults apply without one")
    p.add_argument("--formation", help="formation name or YAML file (overrides the scenario)")
    p.add_argument("--dynamics", choices=["single", "double"], help="single or double integrator")
    p.add_argument("--iterations", type=int, help="most iterations to run")
    p.add_argument("--seed", type=int, help="seed of the random start")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override an algorithm parameter, e.g. --set tau=0.2 (repeatable)")
    p.add_argument("--json", action="store_true", help="print a JSON summary instead of text")
    p.add_argument("--plot", metavar="FILE.png", help="write a picture of the run (as the paper's Figure 2)")
    p.add_argument("--trials", type=int, metavar="N", help="Monte Carlo: N random starts per cell")
    p.add_argument("--formations", help="trials: comma-separated formation names (default: all)")
    p.add_argument("--dynamics-list", default="single,double", help="trials: dynamics to compare")
    p.add_argument("--assignments", default="joint,greedy", help="trials: assignments to compare")
    p.add_argument("--kernels", default=None, help="trials: kernels to compare (default: the scenario's)")
    trials_cli.add_arguments(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from carbot import extras
    from carbot.sim.scenario import apply_overrides, load_scenario

    if args.plot:
        extras.require("matplotlib", "--plot")
    scenario, base = load_scenario(args.scenario)
    scenario = apply_overrides(scenario, args.set)
    if args.formation:
        scenario = replace(scenario, formation=args.formation)
        base = None
    if args.dynamics:
        scenario = replace(scenario, dynamics=args.dynamics)
    if args.iterations is not None:
        if args.iterations < 1:
            raise ConfigError("--iterations", "", f"expected a positive number, got {args.iterations}")
        scenario = replace(scenario, iterations=args.iterations)
    if args.seed is not None:
        scenario = replace(scenario, start=replace(scenario.start, seed=args.seed))
    if args.trials is not None:
        return _run_trials(scenario, args)
    return _run_one(scenario, base, args)


def _run_one(scenario, base, args) -> int:
    from carbot.sim.points import simulate
    from carbot.sim.scenario import build

    formation, start, sensing = build(scenario, base, args.scenario or "scenario")
    result = simulate(formation, scenario.params, start, scenario.dynamics, scenario.iterations, sensing)
    summary = {"formation": formation.name, "dynamics": scenario.dynamics, "agents": len(formation),
               **result.summary()}
    if args.plot:
        from carbot.sim.plot import plot_run

        state = f"converged in {result.success_iteration} iterations" if result.converged else "did not converge"
        plot_run(result, formation, args.plot,
                 title=f"{formation.name}, {scenario.dynamics} integrator, {scenario.params.assignment}: {state}")
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        verdict = (f"converged after {result.success_iteration} iterations" if result.converged
                   else f"not converged after {scenario.iterations} iterations")
        print(f"{formation.name}: {len(formation)} agents, {scenario.dynamics} integrator, "
              f"{scenario.params.assignment} assignment, {scenario.params.kernel} kernel: {verdict}")
        print(f"  shape error {result.shape_error:.3f} m, closest approach {result.min_distance:.3f} m "
              f"(r_d = {scenario.params.r_d} m), collisions {result.collisions}")
        print(f"  final D per agent: {', '.join(f'{c:.4f}' for c in result.final_costs)} "
              f"(delta = {scenario.params.delta})")
        if args.plot:
            print(f"  plot written to {args.plot}")
    return 0 if result.converged else 1


def _run_trials(scenario, args) -> int:
    from carbot.sim.scenario import build
    from carbot.sim.trials import format_table, known_formations, run_trials

    if args.trials < 1:
        raise ConfigError("--trials", "", f"expected a positive number, got {args.trials}")
    formations = args.formations.split(",") if args.formations else known_formations()
    dynamics = _choices(args.dynamics_list, {"single", "double"}, "--dynamics-list")
    assignments = _choices(args.assignments, {"greedy", "joint"}, "--assignments")
    kernels = _choices(args.kernels or scenario.params.kernel, {"paper", "convolved"}, "--kernels")
    runner = trials_cli.runner(args)
    for name in formations:  # report a bad formation or start here, not from a worker process
        build(replace(scenario, formation=name), source=args.scenario or "scenario", trial=0)
    rows = run_trials(scenario, args.trials, formations, dynamics, assignments, kernels, runner)
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        print(format_table(rows, scenario.params))
    sys.stdout.flush()
    return 0


def _choices(text: str, allowed: set[str], option: str) -> list[str]:
    items = [t.strip() for t in text.split(",") if t.strip()]
    bad = [t for t in items if t not in allowed]
    if bad or not items:
        raise ConfigError(option, "", f"expected a comma-separated list of {', '.join(sorted(allowed))}, got {text!r}")
    return items
