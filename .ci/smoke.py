"""Smoke test of an installed wheel, run from outside the repository by ``.ci/run``.

Checks that ``import mmm`` resolves to the installed package (not the source tree), that the
bundled URDFs ship in the wheel, and that the ``mmm`` command plans, simulates and views.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from importlib.metadata import distribution
from pathlib import Path

import mmm
from mmm.description import bundled, bundled_names

here = Path(mmm.__file__).resolve()
assert "site-packages" in here.parts, f"mmm imported from {here}, not from the installed wheel"
assert distribution("macromicro").version == mmm.__version__
for name in ("paper_4dof.urdf", "micro_3dof.urdf", "ur5_flexible.toml"):
    assert name in bundled_names(), f"{name} is missing from the wheel"
arm = mmm.load(bundled("paper_4dof.urdf"))
print(f"installed mmm {mmm.__version__} at {here.parent}; arm {arm.name}, {arm.n_joints} joints")
urdf = str(bundled("paper_4dof.urdf"))
with tempfile.TemporaryDirectory() as tmp:
    t = Path(tmp)
    steps = [
        ["info", urdf],
        [
            "plan",
            urdf,
            "--circle",
            "0.8",
            "0.2",
            "--start",
            "1.0",
            "0.2",
            "--samples",
            "30",
            "--duration",
            "4",
            "--out",
            str(t / "plan.json"),
        ],
        ["simulate", urdf, str(t / "plan.json"), "--out", str(t / "sim.npz")],
        ["view", urdf, str(t / "plan.json"), "--html", str(t / "view.html"), "--no-open"],
    ]
    for argv in steps:
        subprocess.run(["mmm", *argv], check=True, cwd=t)
    assert (t / "view.html").stat().st_size > 100_000
print("smoke test passed")
sys.exit(0)
