"""The strategies on 8 random reachable circles of the paper arm (README's robustness table).

    python examples/random_circles.py [--out study.json]

Each circle (radius 0.1-0.25 m, 120 samples over 4 s, s-curve time law; family seed 0) is
planned with the default whole-path optimiser (seed 0) and simulated in closed loop with
``none``, ``fixed``, ``tip``, ``full`` and ``full`` with the dynamic feed-forward.  Prints the
Markdown table of tip error RMS (mm) that README shows; ``--out`` also writes the numbers as JSON
(m).  Takes about a minute (a progress bar with ETA on stderr; plain lines when piped).
"""

from __future__ import annotations

import argparse
import json
import time

from mmm import Progress
from mmm.files import atomic_write_text
from mmm.reproduce import random_circles


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=8, help="number of circles (default: 8)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the circle family (default: 0)")
    ap.add_argument(
        "--paper-law",
        action="store_true",
        help="simulate with the paper's one-step compensation law (2 Hz micro) instead",
    )
    ap.add_argument("--out", help="also write the study's numbers to this JSON file")
    args = ap.parse_args()
    t0 = time.perf_counter()
    bar = Progress(f"{args.count} circles")
    study = random_circles.run(
        count=args.count, family_seed=args.seed, paper_law=args.paper_law, progress=bar
    )
    bar.done()
    print(study.markdown())
    print(f"\n({time.perf_counter() - t0:.0f} s)")
    if args.out:
        atomic_write_text(args.out, json.dumps(study.summary(), indent=1))


if __name__ == "__main__":
    main()
