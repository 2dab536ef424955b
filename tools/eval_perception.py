"""Perception's accuracy on random scenes: the figures of issue 4.

    python tools/eval_perception.py [--scans 1000] [--first-seed 0] [--corners] [--json] [--failures N]

Each scan is a random room (4x4 to 10x8 m, the column in the NE corner,
1-7 other cars, random clutter; with --corners, round bins and boxes near the
column's size in the other corners too; `carbot.world.generate`) seen by the A1M8
model with its noise. Prints the heading error (median, 99th percentile) over
the scans whose status is ok, how often ok came although the column was
completely hidden, the recall of cars within 6 m and at least half visible,
the share of ok scans with a ghost, and the median centre error; with
--failures, the first N bad cases by seed.
"""

from __future__ import annotations

import argparse
import json

from carbot.sim.perception import MATCH_DISTANCE, RECALL_RANGE, evaluate

TARGETS = {  # issue 4
    "heading_median_deg": ("<=", 1.0),
    "heading_p99_deg": ("<=", 3.0),
    "ok_while_column_hidden": ("<=", 0),
    "recall": (">=", 0.98),
    "ghost_scan_rate": ("<=", 0.01),
    "centre_error_median_m": ("<=", 0.05),
    "wrong_heading_rate": ("<=", 0.001),  # issue 25: a heading more than 5 deg off, of the ok scans
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scans", type=int, default=1000)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--corners", action="store_true",
                        help="furniture in the corners without the column: round bins, boxes near its size")
    parser.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    parser.add_argument("--failures", type=int, default=0, metavar="N",
                        help="also list the first N bad cases (a ghost with the object nearest to it)")
    args = parser.parse_args()

    figures = evaluate(args.scans, args.first_seed, corners=args.corners)
    summary = figures.summary()
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"{summary['scans']} scans (seeds {args.first_seed}..{args.first_seed + args.scans - 1}); "
              f"statuses: {summary['statuses']}")
        print(f"column completely hidden in {summary['column_hidden_scans']} scans; status ok in "
              f"{summary['ok_rate_column_half_visible']:.1%} of the scans with at least half of it visible")
        print(f"neighbours expected (within {RECALL_RANGE} m, at least half visible, ok scans): "
              f"{summary['expected_neighbours']}; matched within {MATCH_DISTANCE} m")
        for key, (sense, target) in TARGETS.items():
            value = summary[key]
            met = value is not None and (value <= target if sense == "<=" else value >= target)
            print(f"  {key:24s} {value if value is None else round(value, 4)!s:>10}   "
                  f"target {sense} {target}   {'met' if met else 'NOT MET'}")
        print(f"  {'heading_max_deg':24s} {summary['heading_max_deg']:.2f}")
        print(f"  {'centre_error_p90_m':24s} {summary['centre_error_p90_m']:.4f}")
        print(f"no_column scans that by_corners=True answers (the daemon's fallback): "
              f"{summary['by_corners_answers']} of {summary['statuses'].get('no_column', 0)}, "
              f"heading error at most {summary['by_corners_max_deg'] or 0.0:.2f} deg")
    for seed, what in figures.failures[:args.failures]:
        print(f"seed {seed}: {what}")


if __name__ == "__main__":
    main()
