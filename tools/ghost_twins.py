"""Ghosts one scan cannot tell from a car: the scene again with a car where the ghost was fitted.

    python tools/ghost_twins.py [--scans 1000] [--first-seed 0] [--list]

For every ghost of `tools/eval_perception.py`'s scenes, the same scene with
the clutter under it taken away and a car standing at the pose perception
fitted, seen with the same noise draws (`carbot.sim.twins`). Prints how
many ghosts are twins of a car that would count for recall (the two scans
the same within 2 sigma, sample by sample) and in how many of the ok scans;
with --list, each ghost and what its twin's scan differs in.
"""

from __future__ import annotations

import argparse

from carbot.sim.twins import ghosts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scans", type=int, default=1000)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--list", action="store_true", help="one line per ghost")
    args = parser.parse_args()

    ok_scans, found = ghosts(args.scans, args.first_seed)
    for ghost in found if args.list else []:
        what = (f"no car fits there ({ghost.why_not})" if ghost.differing is None else
                f"the car's scan differs in {ghost.differing} samples"
                + ("; a twin that counts for recall" if ghost.twin else ""))
        print(f"seed {ghost.seed}: ghost at {ghost.range:.1f} m, {ghost.points} returns; {what}")
    twin_scans = {ghost.seed for ghost in found if ghost.twin}
    print(f"{len(found)} ghosts in {ok_scans} ok scans (seeds {args.first_seed}.."
          f"{args.first_seed + args.scans - 1}); {sum(g.twin for g in found)} are twins of a car that counts "
          f"for recall, in {len(twin_scans)} scans ({len(twin_scans) / max(ok_scans, 1):.1%} of the ok scans)")


if __name__ == "__main__":
    main()
