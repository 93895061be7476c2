"""The ``mmm`` command line: ``mmm info | plan | simulate | view | reproduce | list | compose``.

User errors (a missing file, an unreachable path, malformed annotations, a plan made for another
arm: every :class:`mmm.MmmError`) print one line ``mmm: error: ...`` on stderr and exit with
status 2; a bug of mmm (:class:`mmm.InternalError`, or any other unexpected exception) prints
one line asking for a report and exits with status 1.  ``--debug`` shows the traceback instead.
``--quiet`` silences everything but errors.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from . import paths, reproduce
from ._version import __version__
from .description.robots import robots, sidecar_file
from .dynamics import natural_frequencies
from .errors import InputError, InternalError, MissingFileError, MmmError
from .kinematics import compose, load
from .planner import OPTIMIZERS, Plan, plan_baseline
from .planner import plan as make_plan
from .planner.timing import DEFAULT_MAX_ACCELERATION
from .simulation import Simulation, simulate
from .simulation.validity import MODES as VALIDITY_MODES
from .viewer import view

if TYPE_CHECKING:
    from .kinematics import Arm
    from .paths import Path as TaskPath

__all__ = ["Progress", "build_parser", "main"]

EXIT_USER_ERROR = 2
EXIT_BUG = 1


class Progress:
    """A one-line progress bar on stderr (``done``/``total`` items); silent when ``quiet``.

    Call it as ``progress(done, total)``: it can be passed to functions that report progress.

    Args:
        label: the text before the bar.
        quiet: print nothing.
        stream: where to print (default: ``sys.stderr``).
    """

    def __init__(self, label: str, quiet: bool = False, stream: TextIO | None = None) -> None:
        self.label = label
        self.quiet = quiet
        self.stream = stream if stream is not None else sys.stderr
        self.start = time.perf_counter()
        self._last = -1
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def __call__(self, done: Any, total: int | None = None) -> None:
        """Show the progress (at most every 10 % when the stream is not a terminal).

        Args:
            done: items done (a number, with ``total``), or anything shown after the label.
            total: items in all, or ``None``.
        """
        if self.quiet:
            return
        if total:
            pct = int(100 * done / total)
            step = 1 if self._tty else 10
            if pct // step == self._last and done < total:
                return
            self._last = pct // step
            bar = "#" * (pct // 4) + "-" * (25 - pct // 4)
            text = f"{self.label} [{bar}] {done}/{total} ({pct:3d} %)"
        else:
            text = f"{self.label} ... {done}"
        end = "\r" if self._tty else "\n"
        print(text, end=end, file=self.stream, flush=True)

    def done(self, message: str = "") -> None:
        """Print the label, the time since construction (s) and ``message``.

        Args:
            message: appended after the time.
        """
        if self.quiet:
            return
        dt = time.perf_counter() - self.start
        pad = " " * 20 if self._tty else ""
        print(f"{self.label}: done in {dt:.1f} s{message}{pad}", file=self.stream, flush=True)


def _say(args: argparse.Namespace, *parts: object) -> None:
    if not args.quiet:
        print(*parts)


def _existing(path: str, what: str) -> Path:
    p = Path(path)
    if not p.is_file():
        raise MissingFileError(f"{what} {str(p)!r} does not exist")
    return p


def _load_arm(args: argparse.Namespace) -> Arm:
    # a file, or a robot name (mmm list); load() says which names exist
    annotations = getattr(args, "annotations", None)
    if annotations is not None:
        _existing(str(sidecar_file(annotations)), "annotations file")
    return load(args.urdf, annotations=annotations, package_dirs=args.package_dir or None)


def _load_plan(path: str, arm: Arm) -> Plan:
    plan = Plan.load(_existing(path, "plan file"))
    plan.check_arm(arm)
    return plan


# ---------------------------------------------------------------------------------- info
def _frequencies(arm: Arm) -> tuple[np.ndarray, str]:
    """First natural frequencies (Hz) of the assembled arm at q = 0, joints locked."""
    omega = np.asarray(natural_frequencies(arm, arm.neutral()), dtype=float)
    return omega / (2 * np.pi), "assembled arm at q = 0, joints locked"


def cmd_info(args: argparse.Namespace) -> int:
    """``mmm info``: print the arm's joints, flexible links and reach.

    Args:
        args: the parsed command line (``urdf``, ``annotations``, ``package_dir``).

    Returns:
        The exit status, 0.

    Raises:
        MmmError: a missing or malformed URDF or annotations file.
    """
    arm = _load_arm(args)
    print(f"arm {arm.name!r} from {args.urdf}  (hash {arm.hash[:16]})")
    kind = "planar (task space 2-D)" if arm.plane is not None else "spatial (task space 3-D)"
    print(f"  {kind}; {arm.n_joints} joints: {arm.n_macro} macro + {arm.n_micro} micro")
    print(f"  division frame {arm.division_frame!r}, tip frame {arm.tip_frame!r}")
    print("joints:")
    print(f"  {'name':<14}{'part':<7}{'kind':<12}{'lower':>9}{'upper':>9}{'cost':>7}{'weight':>8}")
    for k, j in enumerate(arm.joints):
        part = "macro" if k < arm.n_macro else "micro"
        print(
            f"  {j.name:<14}{part:<7}{j.kind:<12}{j.lower:>9.4g}{j.upper:>9.4g}"
            f"{j.cost:>7.3g}{j.weight:>8.3g}"
        )
    if arm.flexible:
        print("flexible links:")
        print(
            f"  {'link':<10}{'L m':>7}{'EI N m^2':>10}{'EI_z':>8}{'rho_A kg/m':>12}{'modes':>6}"
            f"{'damping':>8}{'eps_max':>9}{'alpha_max':>10}"
        )
        for f in arm.flexible:
            print(
                f"  {f.link:<10}{f.length:>7.4g}{f.EI:>10.4g}{f.EI_z:>8.4g}{f.rho_A:>12.4g}"
                f"{f.modes:>6d}{f.damping:>8.3g}{f.eps_max:>9.3g}{f.alpha_max:>10.3g}"
            )
        freqs, how = _frequencies(arm)
        shown = ", ".join(f"{x:.3g}" for x in np.ravel(freqs)[:6])
        print(f"  first natural frequencies (Hz): {shown}  [{how}]")
    else:
        print("flexible links: none")
    r = arm.reach()
    print(
        f"reach: macro (base -> division point) [{r.macro_min:.4g}, {r.macro_max:.4g}] m, "
        f"micro (division point -> tip) [{r.micro_min:.4g}, {r.micro_max:.4g}] m"
    )
    return 0


# ---------------------------------------------------------------------------------- plan
def _read_waypoints(path: str) -> np.ndarray:
    p = _existing(path, "waypoints file")
    try:
        if p.suffix.lower() == ".json":
            pts = np.asarray(json.loads(p.read_text()), dtype=float)
        else:
            text = p.read_text().replace(",", " ")
            pts = np.loadtxt(text.splitlines(), ndmin=2)
    except (ValueError, TypeError) as exc:
        raise InputError(
            f"waypoints file {path!r} is not a list of points (one 'x y [z]' per line, or JSON "
            f"[[x, y], ...]): {exc}"
        ) from None
    return pts


def _make_path(args: argparse.Namespace) -> TaskPath:
    given = [a for a in ("circle", "line", "waypoints") if getattr(args, a) is not None]
    if len(given) != 1:
        raise InputError(
            "give exactly one path: --circle CX CY [CZ] --start SX SY [SZ], "
            "--line X0 Y0 X1 Y1 (or 3-D), or --waypoints FILE"
        )
    if args.circle is not None:
        if args.start is None:
            raise InputError("--circle needs --start SX SY [SZ] (the circle's first point)")
        return paths.circle(
            args.circle,
            args.start,
            samples=args.samples,
            duration=_path_duration(args),
            turns=args.turns,
            time_law=args.time_law,
        )
    if args.line is not None:
        if len(args.line) not in (4, 6):
            raise InputError(
                f"--line takes 4 (planar) or 6 (spatial) numbers, got {len(args.line)}"
            )
        h = len(args.line) // 2
        return paths.line(
            args.line[:h],
            args.line[h:],
            samples=args.samples,
            duration=_path_duration(args),
            time_law=args.time_law,
        )
    pts = _read_waypoints(args.waypoints)
    return paths.waypoints(
        pts, samples=args.samples, duration=_path_duration(args), time_law=args.time_law
    )


def _duration(text: str) -> float | str:
    """``--duration``: seconds (> 0) or ``auto``."""
    if text.strip().lower() == "auto":
        return "auto"
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"invalid duration {text!r}: expected seconds > 0 or 'auto'"
        ) from None
    if not (np.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"invalid duration {text!r}: expected seconds > 0")
    return value


def _path_duration(args: argparse.Namespace) -> float:
    """The duration the path is built with (``auto``: built with 4 s, then retimed by plan)."""
    return 4.0 if args.duration == "auto" else float(args.duration)


def cmd_plan(args: argparse.Namespace) -> int:
    """``mmm plan``: plan a path and write the plan file.

    Args:
        args: the parsed command line (the arm, the path, the planner's options, ``out``).

    Returns:
        The exit status, 0.

    Raises:
        MmmError: a missing or malformed input, or an unreachable path.
    """
    arm = _load_arm(args)
    path = _make_path(args)
    paths.check_reachable(arm, path)
    progress = Progress(f"planning {len(path)} samples ({args.strategy})", args.quiet)
    progress("started")
    if args.strategy == "full":
        plan = make_plan(
            arm,
            path,
            a1=args.a1,
            a2=args.a2,
            lam=args.lam,
            seed=args.seed,
            optimizer=args.optimizer,
            # mmm.plan calls progress(done, total) per sample
            progress=None if args.quiet else progress,
            duration="auto" if args.duration == "auto" else None,
            max_velocity=args.max_velocity,
            max_acceleration=args.max_acceleration,
            check_limits=not args.no_limit_check,
            **_budget(args),
        )
    else:
        plan = plan_baseline(arm, path, strategy=args.strategy, seed=args.seed, lam=args.lam)
    out = Path(args.out)
    plan.save(out)
    ic = np.asarray(plan.compensability, dtype=float)
    ie = np.asarray(plan.energy, dtype=float)
    progress.done(f": mean Ic {np.mean(ic):.4g}, total Ie {np.sum(ie):.4g}")
    _say(args, f"wrote {out} ({len(path)} samples, strategy {plan.strategy}, arm {arm.hash[:12]})")
    return 0


def _budget(args: argparse.Namespace) -> dict[str, int]:
    """The optimiser budget options given on the command line (``--population`` ...)."""
    out = {}
    for key in ("population", "generations", "bits"):
        value = getattr(args, key, None)
        if value is not None:
            if value < 1:
                raise InputError(f"--{key} {value}; expected an integer >= 1")
            out[key] = int(value)
    return out


# ---------------------------------------------------------------------------------- list
def cmd_list(args: argparse.Namespace) -> int:
    """``mmm list``: the robot names every command accepts, one line each.

    Args:
        args: the parsed command line (``all``: example-robot-data robots too).

    Returns:
        The exit status, 0.
    """
    entries = robots(include_example_robot_data=args.all)
    width = max(len(e.name) for e in entries)
    for e in entries:
        print(f"{e.name:<{width}}  {e.kind:<18}  {e.summary}")
    if not args.all:
        _say(args, "(--all also lists the example-robot-data robots, for mmm compose)")
    return 0


# ---------------------------------------------------------------------------------- compose
def cmd_compose(args: argparse.Namespace) -> int:
    """``mmm compose``: mount a micro on a macro and write the combined annotated URDF.

    Args:
        args: the parsed command line (``macro``, ``micro``, ``mount``, ``replace``,
            ``placement``, ``rpy``, ``prefix``, ``annotations``, ``out``).

    Returns:
        The exit status, 0.

    Raises:
        MmmError: unknown robots or files, or descriptions that cannot be composed.
    """
    import pinocchio as pin

    rpy = np.asarray(args.rpy, dtype=float)
    xyz = np.asarray(args.xyz, dtype=float)
    if not (np.all(np.isfinite(rpy)) and np.all(np.isfinite(xyz))):
        raise InputError(f"--xyz {args.xyz} --rpy {args.rpy}; expected finite numbers (m, rad)")
    arm = compose(
        args.macro,
        args.micro,
        args.mount,
        args.annotations,
        placement=pin.SE3(pin.rpy.rpyToMatrix(*rpy), xyz),
        replace=args.replace,
        prefix=args.prefix,
        package_dirs=args.package_dir or None,
    )
    out = Path(args.out)
    out.write_text(arm.urdf_xml)
    _say(args, f"wrote {out}: {arm!r}")
    return 0


# ---------------------------------------------------------------------------------- simulate
def cmd_simulate(args: argparse.Namespace) -> int:
    """``mmm simulate``: simulate a plan file and write the simulation file.

    Args:
        args: the parsed command line (the arm, ``plan``, ``strategy``, ``dt`` s,
            ``integrator``, ``duration`` s, ``hold``, ``out``).

    Returns:
        The exit status, 0.

    Raises:
        MmmError: a missing or malformed input, a plan of another arm, or a diverged run.
    """
    arm = _load_arm(args)
    plan = _load_plan(args.plan, arm)
    progress = Progress(f"simulating ({args.strategy})", args.quiet)

    def report(fraction: float, t: float | None = None) -> None:
        progress(round(100 * fraction), 100)

    # None and False are the defaults of duration, extend and progress
    sim = simulate(
        arm,
        plan,
        strategy=args.strategy,
        progress=False if args.quiet else report,
        dt=args.dt,
        integrator=args.integrator,
        duration=args.duration,
        extend="hold" if args.hold else None,
        validity=args.validity,
        feedforward=args.feedforward,
    )
    out = Path(args.out)
    sim.save(out)
    progress.done(
        f": tip error rms {sim.tip_error_rms * 1e3:.4g} mm, max {sim.tip_error_max * 1e3:.4g} mm"
    )
    _say(args, f"validity: {sim.validity.get('message', 'not checked')}")
    _say(args, f"wrote {out}")
    return 0


# ---------------------------------------------------------------------------------- view
def cmd_view(args: argparse.Namespace) -> int:
    """``mmm view``: show the arm, a plan and a simulation (live viewer or HTML page).

    Args:
        args: the parsed command line (the arm, ``plan``, ``sim``, ``html``, ``no_open``,
            ``exaggeration``, ``deflection``, ``at`` s, ``timeout`` s).

    Returns:
        The exit status, 0 (also after Ctrl-C).

    Raises:
        MmmError: a missing or malformed input, or a plan or simulation of another arm.
    """
    arm = _load_arm(args)
    plan = _load_plan(args.plan, arm) if args.plan else None
    sim = None
    if args.sim:
        sim = Simulation.load(_existing(args.sim, "simulation file"))
        sim.check_arm(arm)
    progress = Progress("building the scene", args.quiet)
    v = view(
        arm,
        plan,
        sim,
        html=args.html,
        open_browser=not args.no_open,
        exaggeration=args.exaggeration,
        deflection=args.deflection,
        at=args.at,
    )
    progress.done(f": deflections x{v.exaggeration:g} ({v.deflection})")
    if args.html:
        _say(args, f"wrote {args.html}  ({v.url})")
        return 0
    try:
        _say(args, f"meshcat viewer at {v.url}  (Ctrl-C to stop)")
        sys.stdout.flush()
        if args.timeout is not None:
            time.sleep(args.timeout)
        else:
            while True:
                time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        v.close()
    return 0


# ---------------------------------------------------------------------------------- reproduce
def cmd_reproduce(args: argparse.Namespace) -> int:
    """``mmm reproduce``: write the paper's figures and ``summary.json`` into a folder.

    Args:
        args: the parsed command line (``out``, ``quick``).

    Returns:
        The exit status, 0.
    """
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    options: dict[str, bool] = {}
    if args.quick:
        options["quick"] = True
    reproduce.run(out, **options)
    _say(args, f"wrote the reproduction into {out}")
    return 0


# ---------------------------------------------------------------------------------- parser
_EXAMPLES = {
    "info": """examples:
  mmm info urdf/paper_4dof.urdf
  mmm info my_arm.urdf --annotations my_arm.mmm.toml --package-dir /path/to/meshes""",
    "plan": """examples:
  mmm plan urdf/paper_4dof.urdf --circle 0.8 0.2 --start 1.0 0.2 --samples 120 --out plan.json
  mmm plan urdf/paper_4dof.urdf --line 0.6 -0.2 0.9 0.3 --samples 50 --duration 2 --out line.npz
  mmm plan urdf/paper_4dof.urdf --waypoints points.csv --a1 1 --a2 1 --lam 2.5 --seed 3 \\
      --out plan.csv
  mmm plan urdf/paper_4dof.urdf --circle 0.8 0.2 --start 1.0 0.2 --strategy fixed --out fixed.json""",
    "simulate": """examples:
  mmm simulate urdf/paper_4dof.urdf plan.json --strategy full --out sim.npz
  mmm simulate urdf/paper_4dof.urdf plan.json --strategy none --dt 5e-4 --out free.npz""",
    "view": """examples:
  mmm view urdf/paper_4dof.urdf                         # the arm alone, live viewer
  mmm view urdf/paper_4dof.urdf plan.json               # live viewer, opens a browser
  mmm view urdf/paper_4dof.urdf plan.json --html out.html --no-open   # standalone page
  mmm view urdf/paper_4dof.urdf plan.json --sim sim.npz --exaggeration 20
  mmm view urdf/paper_4dof.urdf plan.json --html moment.html --at 1.5 --no-open""",
    "list": """examples:
  mmm list
  mmm list --all""",
    "compose": """examples:
  mmm compose ur5 micro_3dof wrist_1_joint --replace --rpy 0 -1.5707963 0 \\
      --annotations ur5_flexible --out ur5_micro.urdf
  mmm compose my_macro.urdf my_micro.urdf flange --xyz 0 0 0.05 --out combined.urdf""",
    "reproduce": """examples:
  mmm reproduce --out results/
  mmm reproduce --out /tmp/quick --quick""",
}

_DESCRIPTIONS = {
    "info": "Joints, macro/micro partition, flexible links (parameters, first natural "
    "frequencies) and reach of an annotated URDF.",
    "plan": "Plan a tip path by task space division (genetic search of the division point, "
    "paper section 2) and write the plan (.json, .npz or .csv by extension) with the arm's "
    "hash, the settings and mmm's version.",
    "simulate": "Simulate a plan on the flexible (assumed-modes) model and write the "
    "simulation (.npz).",
    "view": "Show the arm, a plan and optionally a simulation in meshcat (a live viewer, or a "
    "standalone HTML page with --html).",
    "reproduce": "Reproduce the paper's figures and tables into a folder.",
    "list": "List the robot names every command accepts in place of a URDF (bundled arms, "
    "named compositions; with --all the example-robot-data robots for compose).",
    "compose": "Mount a micro arm on a macro arm (URDF files or robot names) and write the "
    "combined annotated URDF.",
}


def _common(debug_default: Any = argparse.SUPPRESS) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument(
        "-q", "--quiet", action="store_true", default=debug_default, help="print nothing but errors"
    )
    p.add_argument(
        "--debug",
        action="store_true",
        default=debug_default,
        help="show the full traceback on errors",
    )
    return p


def _arm_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("urdf", metavar="ARM", help="annotated URDF of the arm, or a name (mmm list)")
    p.add_argument("--annotations", metavar="FILE", help="TOML sidecar with mmm annotations")
    p.add_argument(
        "--package-dir",
        metavar="DIR",
        action="append",
        help="folder where package:// meshes resolve (repeatable)",
    )


def build_parser() -> argparse.ArgumentParser:
    """The ``mmm`` argument parser with its sub-commands.

    Returns:
        The parser; each sub-command sets ``func`` to its ``cmd_*`` function.
    """
    parser = argparse.ArgumentParser(
        prog="mmm",
        parents=[_common(False)],
        description="mmm: flexible macro-micro manipulators (plan, simulate, view).",
        epilog="Run 'mmm COMMAND --help' for a command's options and examples.",
    )
    parser.add_argument("--version", action="version", version=f"mmm {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    common = _common()

    def add(name: str) -> argparse.ArgumentParser:
        return sub.add_parser(
            name,
            parents=[common],
            help=_DESCRIPTIONS[name].split(" (")[0].split(".")[0],
            description=_DESCRIPTIONS[name],
            epilog=_EXAMPLES[name],
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )

    p = add("info")
    _arm_args(p)
    p.set_defaults(func=cmd_info)

    p = add("plan")
    _arm_args(p)
    g = p.add_argument_group("path (give one)")
    g.add_argument(
        "--circle",
        nargs="+",
        type=float,
        metavar="C",
        help="circle centre CX CY [CZ] (m); needs --start",
    )
    g.add_argument(
        "--start",
        nargs="+",
        type=float,
        metavar="S",
        help="first point of the circle SX SY [SZ] (m)",
    )
    g.add_argument("--turns", type=float, default=1.0, help="circle revolutions (default 1)")
    g.add_argument(
        "--line",
        nargs="+",
        type=float,
        metavar="X",
        help="straight line X0 Y0 X1 Y1 (or 6 numbers in 3-D), m",
    )
    g.add_argument(
        "--waypoints",
        metavar="FILE",
        help="polyline through the points of FILE (CSV/whitespace 'x y [z]' or JSON)",
    )
    g.add_argument(
        "--samples",
        type=int,
        default=None,
        help="samples along the path (default 120; waypoints: as given)",
    )
    g.add_argument(
        "--duration",
        type=_duration,
        default=4.0,
        metavar="SECONDS|auto",
        help="path duration in seconds (default 4), or 'auto': the shortest that respects the "
        "joint limits",
    )
    g.add_argument(
        "--time-law",
        choices=paths.TIME_LAWS,
        default="s-curve",
        help="how the samples are placed along the path in time (default s-curve: the motion "
        "starts and ends at rest)",
    )
    o = p.add_argument_group("planner")
    o.add_argument("--a1", type=float, default=1.0, help="weight of compensability Ic")
    o.add_argument("--a2", type=float, default=1.0, help="weight of energy Ie")
    o.add_argument("--lam", type=float, default=2.5, help="energy scale lambda of eq. (33)")
    o.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    o.add_argument(
        "--optimizer",
        choices=OPTIMIZERS,
        default="path",
        help="division-point optimiser (default %(default)s)",
    )
    o.add_argument("--population", type=int, metavar="N", help="GA population per sample")
    o.add_argument("--generations", type=int, metavar="N", help="GA generations per sample")
    o.add_argument("--bits", type=int, metavar="N", help="grid bits per division coordinate")
    lim = p.add_argument_group("joint limits (checked on the planned motion)")
    lim.add_argument(
        "--max-velocity",
        type=float,
        default=None,
        metavar="RAD_S",
        help="joint velocity limit for every joint, rad/s (default: the URDF's <limit velocity>)",
    )
    lim.add_argument(
        "--max-acceleration",
        type=float,
        default=DEFAULT_MAX_ACCELERATION,
        metavar="RAD_S2",
        help="joint acceleration limit for every joint, rad/s^2 (default %(default)g)",
    )
    lim.add_argument(
        "--no-limit-check",
        action="store_true",
        help="write the plan even when it breaks a joint limit",
    )
    o.add_argument(
        "--strategy",
        choices=("full", "fixed", "tip"),
        default="full",
        help="full: task space division (default); fixed / tip: baselines of Fig. 5",
    )
    p.add_argument("--out", required=True, metavar="FILE", help="output plan: .json, .npz or .csv")
    p.set_defaults(func=cmd_plan)

    p = add("list")
    p.add_argument("--all", action="store_true", help="also list example-robot-data robots")
    p.set_defaults(func=cmd_list)

    p = add("compose")
    p.add_argument("macro", help="the macro: URDF file or robot name (e.g. ur5)")
    p.add_argument("micro", help="the micro: URDF file or robot name (e.g. micro_3dof)")
    p.add_argument("mount", help="macro link (or joint) the micro's root is mounted on")
    p.add_argument("--replace", action="store_true", help="replace the mount joint and outboard")
    p.add_argument("--xyz", nargs=3, type=float, default=[0.0, 0.0, 0.0], metavar="M")
    p.add_argument("--rpy", nargs=3, type=float, default=[0.0, 0.0, 0.0], metavar="RAD")
    p.add_argument("--prefix", default="", help="prefix for the micro's link/joint names")
    p.add_argument("--annotations", metavar="FILE", help="TOML sidecar (or a bundled name)")
    p.add_argument("--package-dir", metavar="DIR", action="append", help="mesh folder")
    p.add_argument("--out", required=True, metavar="FILE", help="the combined URDF to write")
    p.set_defaults(func=cmd_compose)

    p = add("simulate")
    _arm_args(p)
    p.add_argument("plan", metavar="PLAN", help="plan file written by 'mmm plan'")
    p.add_argument(
        "--strategy",
        choices=("full", "none", "fixed", "tip"),
        default="full",
        help="micro compensation strategy (default full)",
    )
    p.add_argument("--dt", type=float, default=1e-3, help="time step, s (default 1e-3)")
    p.add_argument(
        "--integrator",
        choices=("rk4-extrapolated", "rk4", "rk4-frozen-mass"),
        default="rk4-extrapolated",
        help="fixed-step integrator (default rk4-extrapolated; rk4 is the tightest)",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        help="simulated time, s (default: the plan's span; longer needs --hold)",
    )
    p.add_argument(
        "--hold",
        action="store_true",
        help="past the plan's last sample, hold its configuration (needed for a longer --duration)",
    )
    p.add_argument(
        "--validity",
        choices=VALIDITY_MODES,
        default="error",
        help="when a link leaves the model's small-deflection range: error (default: exit 2 "
        "saying when and how far), warn (write the simulation, marked invalid) or off",
    )
    p.add_argument(
        "--feedforward",
        action="store_true",
        help="add the model's predicted deflection as feed-forward of the micro correction",
    )
    p.add_argument("--out", required=True, metavar="FILE", help="output simulation (.npz)")
    p.set_defaults(func=cmd_simulate)

    p = add("view")
    _arm_args(p)
    p.add_argument("plan", metavar="PLAN", nargs="?", help="plan file (optional)")
    p.add_argument("--sim", metavar="FILE", help="simulation file written by 'mmm simulate'")
    p.add_argument(
        "--html",
        metavar="FILE",
        help="write a standalone HTML page instead of serving a live viewer",
    )
    p.add_argument("--no-open", action="store_true", help="do not open a browser")
    p.add_argument(
        "--exaggeration",
        type=float,
        default=None,
        help="display factor for deflections (default: automatic)",
    )
    p.add_argument(
        "--deflection",
        choices=("auto", "quasi-static", "none"),
        default="auto",
        help="deflections drawn for a plan (default auto: the simulation's, else quasi-static)",
    )
    p.add_argument(
        "--at",
        type=float,
        default=None,
        metavar="SECONDS",
        help="show this moment of the motion, paused (default: play from the start)",
    )
    p.add_argument(
        "--timeout",
        type=float,
        default=None,
        help="live viewer: stop the server after this many seconds (default: Ctrl-C)",
    )
    p.set_defaults(func=cmd_view)

    p = add("reproduce")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--quick", action="store_true", help="fewer samples and generations")
    p.set_defaults(func=cmd_reproduce)
    return parser


def _bug(exc: BaseException) -> int:
    print(
        f"mmm: internal error: {type(exc).__name__}: {_one_line(exc)} (a bug of mmm, not of "
        "your input: please report it with the command line and the output of --debug)",
        file=sys.stderr,
    )
    return EXIT_BUG


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``mmm`` console script; returns the exit status.

    Args:
        argv: the arguments (default: ``sys.argv[1:]``).

    Returns:
        0 on success, 2 on a user error, 1 on a bug of mmm, 130 on Ctrl-C.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_USER_ERROR
    if args.command == "plan" and args.samples is None and args.waypoints is None:
        args.samples = 120
    try:
        return int(args.func(args) or 0)
    except InternalError as exc:
        if args.debug:
            raise
        return _bug(exc)
    except (MmmError, FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        if args.debug:
            raise
        print(f"mmm: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        if args.debug:
            raise
        print("mmm: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # anything else is a bug of mmm, reported as one
        if args.debug:
            raise
        return _bug(exc)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
