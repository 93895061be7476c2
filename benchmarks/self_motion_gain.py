"""What the planner's first-sample self-motion search gains (docs/redundancy.md).

For an arm with a redundant sub-arm, the best compensability ``Ic`` over the whole coarse
division grid (3 bits per coordinate) of a few task points, with the self-motion search
(17 seeds, the largest ``Ic`` kept) and with the self-motion closest to the neutral
configuration only (``examples/ur5_macro.py``'s :func:`self_motion_gain`):

  * the spatial 3 + 4 arm (``urdf/spatial_3_4.urdf``: a redundant 4-joint micro), 5 points of
    a 3-D circle of radius 0.05 m;
  * the whole UR5 macro + micro_3dof (a redundant macro): ``examples/ur5_macro.py`` reports it
    in its summary (README).

Run:  python benchmarks/self_motion_gain.py
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

import mmm

ROOT = Path(__file__).resolve().parents[1]
#: a pose of the spatial 3 + 4 arm, rad
Q_RED = np.array([0.3, 0.4, -0.8, 0.2, 0.5, -1.0, 0.6])


def main() -> None:
    spec = importlib.util.spec_from_file_location("ur5_macro", ROOT / "examples" / "ur5_macro.py")
    assert spec is not None and spec.loader is not None
    ex = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ex)
    arm = mmm.load(ROOT / "urdf" / "spatial_3_4.urdf")
    c = arm.tip(Q_RED)
    path = mmm.paths.circle(center=c, start=c + np.array([0.05, 0.0, 0.0]), samples=5)
    ratios = []
    print("redundant micro (spatial_3_4), best Ic of the coarse grid (3 bits):")
    print(f"{'task point (m)':>32s} {'searched':>10s} {'neutral':>10s} {'gain':>7s}")
    for p in path.points:
        g = ex.self_motion_gain(arm, p, 3)
        r = g["best_ic_searched"] / g["best_ic_neutral"]
        ratios.append(r)
        print(
            f"{np.round(p, 4).tolist()!s:>32s} {g['best_ic_searched']:10.5f} "
            f"{g['best_ic_neutral']:10.5f} {100 * (r - 1):6.1f}%"
        )
    print(
        f"gain: median {100 * (np.median(ratios) - 1):.1f} %, "
        f"max {100 * (np.max(ratios) - 1):.1f} %"
    )


if __name__ == "__main__":
    main()
