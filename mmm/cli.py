"""The ``mmm`` command line: ``mmm info | plan | simulate | view | reproduce | list | compose``.

User errors (a missing file, an unreachable path, malformed annotations, a plan made for another
arm: every :class:`mmm.MmmError`) print one line ``mmm: error: ...`` on stderr and exit with
status 2; a bug of mmm (:class:`mmm.InternalError`, or any other unexpected exception) prints
one line asking for a report and exits with status 1.  ``--debug`` shows the traceback instead.
``--quiet`` silences everything but errors, ``--verbose`` shows the library's log messages
(the ``mmm`` logger).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import os
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn, TextIO

import numpy as np

from . import paths, reproduce
from ._version import __version__
from .description.robots import robots, sidecar_file
from .dynamics import natural_frequencies
from .errors import InputError, InternalError, MissingFileError, MmmError, OutputError
from .files import atomic_write_text, check_output
from .kinematics import compose, load
from .planner import OPTIMIZERS, Plan, plan_baseline
from .planner import plan as make_plan
from .planner.floor import DEFAULT_MIN_COMPENSABILITY
from .planner.plan_file import FORMATS as PLAN_FORMATS
from .planner.plan_file import sidecar_of
from .planner.timing import DEFAULT_MAX_ACCELERATION
from .progress import Progress
from .simulation import Simulation, simulate
from .simulation.validity import MODES as VALIDITY_MODES
from .viewer import view

if TYPE_CHECKING:
    from .kinematics import Arm
    from .paths import Path as TaskPath

__all__ = ["Progress", "build_parser", "main", "table"]

EXIT_USER_ERROR = 2
EXIT_BUG = 1


class _StderrHandler(logging.StreamHandler):
    """A handler writing to the current ``sys.stderr`` (also when it is replaced later)."""

    @property
    def stream(self) -> TextIO:
        return sys.stderr

    @stream.setter
    def stream(self, value: TextIO) -> None:
        pass


def _setup_logging(args: argparse.Namespace) -> None:
    """Library messages (the ``mmm`` logger) to stderr: errors only with ``--quiet``, warnings
    by default, everything (debug) with ``--verbose``."""
    level = logging.ERROR if args.quiet else logging.DEBUG if args.verbose else logging.WARNING
    logger = logging.getLogger("mmm")
    logger.setLevel(level)
    if not any(getattr(h, "_mmm_cli", False) for h in logger.handlers):
        handler = _StderrHandler()
        handler.setFormatter(logging.Formatter("%(name)s: %(message)s"))
        handler._mmm_cli = True  # type: ignore[attr-defined]
        logger.addHandler(handler)


def _say(args: argparse.Namespace, *parts: object) -> None:
    if not args.quiet:
        try:
            print(*parts, flush=True)
        except BrokenPipeError:  # the reader is gone (``| head``): finish the work quietly
            _silence_stdout()
            args.quiet = True


def _silence_stdout() -> None:
    """Point stdout at /dev/null (after a broken pipe), so that its final flush is quiet."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # pragma: no cover - no real stdout
        pass
    finally:
        os.close(devnull)


def _existing(path: str, what: str) -> Path:
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{what} {str(p)!r} is a directory, not a file")
    if not p.is_file():
        raise MissingFileError(f"{what} {str(p)!r} does not exist")
    return p


def _load_arm(args: argparse.Namespace) -> Arm:
    # a file, or a robot name (mmm list); load() says which names exist
    annotations = getattr(args, "annotations", None)
    if annotations is not None:
        _existing(str(sidecar_file(annotations)), "annotations file")
    return load(args.urdf, annotations=annotations, package_dirs=args.package_dir or None)


def _load_plan(path: str, arm: Arm, force: bool = False) -> Plan:
    """Load and verify a plan (fingerprint, joints, tip on path); ``force``: warn instead
    about another arm's fingerprint or a tip off the path."""
    plan = Plan.load(_existing(path, "plan file"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        plan.verify(arm, source=path, force=force)
    for w in caught:
        print(f"mmm: warning: {w.message}", file=sys.stderr)
    if force and plan.arm_hash != arm.hash:
        plan = dataclasses.replace(plan, arm_hash=arm.hash)
    return plan


# ---------------------------------------------------------------------------------- info
def _frequencies(arm: Arm) -> tuple[np.ndarray, str]:
    """First natural frequencies (Hz) of the assembled arm at q = 0, joints locked."""
    omega = np.asarray(natural_frequencies(arm, arm.neutral()), dtype=float)
    return omega / (2 * np.pi), "assembled arm at q = 0, joints locked"


def table(headers: Sequence[str], rows: Sequence[Sequence[object]], indent: int = 2) -> str:
    """An aligned plain-text table: text columns left-aligned, numbers right-aligned, every
    column as wide as its widest cell (so long names never run into the next column).

    Args:
        headers: the column titles.
        rows: the cells, one sequence per row (numbers are shown with 4 significant digits).
        indent: spaces before each line.

    Returns:
        The table, one line per row after the header line and a rule, no final newline.
    """

    def cell(x: object) -> str:
        if isinstance(x, bool | str):
            return str(x)
        if isinstance(x, int | np.integer):
            return str(int(x))
        if isinstance(x, float | np.floating):
            return f"{float(x):.4g}"
        return str(x)

    text = [[cell(x) for x in r] for r in rows]
    numeric = [
        all(not isinstance(r[k], str) for r in rows) if rows else False for k in range(len(headers))
    ]
    widths = [max([len(h), *(len(r[k]) for r in text)]) for k, h in enumerate(headers)]

    def line(cells: Sequence[str]) -> str:
        parts = [c.rjust(w) if num else c.ljust(w)
                 for c, w, num in zip(cells, widths, numeric, strict=True)]  # fmt: skip
        return (" " * indent + "  ".join(parts)).rstrip()

    rule = " " * indent + "  ".join("-" * w for w in widths)
    return "\n".join([line([str(h) for h in headers]), rule, *(line(r) for r in text)])


def cmd_info(args: argparse.Namespace) -> int:
    """``mmm info``: print the arm's joints, flexible links and reach as aligned tables.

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
    rows = [
        [
            j.name,
            "macro" if k < arm.n_macro else "micro",
            j.kind,
            j.lower,
            j.upper,
            j.cost,
            j.weight,
            "-" if j.rotor_inertia is None else j.rotor_inertia,
        ]
        for k, j in enumerate(arm.joints)
    ]
    print(table(["name", "part", "kind", "lower", "upper", "cost", "weight", "rotor"], rows))
    print(
        "  units: lower and upper rad (m for prismatic joints); rotor: declared reflected rotor "
        "inertia, kg m^2 ('-': the simulator's default rule)"
    )
    if arm.flexible:
        print("flexible links:")
        rows = [
            [
                f.link,
                f.length,
                f.EI,
                f.EI_z,
                f.rho_A,
                int(f.modes),
                f.damping,
                f.eps_max,
                f.alpha_max,
            ]
            for f in arm.flexible
        ]
        headers = ["link", "L", "EI", "EI_z", "rho_A", "modes", "damping", "eps_max",
                   "alpha_max"]  # fmt: skip
        print(table(headers, rows))
        print(
            "  units: L m, EI and EI_z N m^2, rho_A kg/m, damping ratio, eps_max m, alpha_max rad"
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
_WAYPOINT_COLUMNS = (("x", "y", "z"), ("p_x", "p_y", "p_z"))


def _read_waypoints(path: str) -> np.ndarray:
    """The points of a waypoints file: JSON ``[[x, y], ...]``, or text with one ``x y [z]``
    per line (commas or spaces; ``#`` comments), optionally under a header line of column
    names, of which ``x y [z]`` or ``p_x p_y [p_z]`` (a plan's CSV) are used."""
    p = _existing(path, "waypoints file")
    what = (
        f"waypoints file {path!r} is not a list of points (one 'x y [z]' per line, optionally "
        "under a header line naming the columns x, y[, z] or p_x, p_y[, p_z]; or JSON "
        "[[x, y], ...])"
    )
    try:
        if p.suffix.lower() == ".json":
            return np.asarray(json.loads(p.read_text()), dtype=float)
        lines = [ln.split("#", 1)[0].replace(",", " ").split() for ln in p.read_text().splitlines()]
        rows = [ln for ln in lines if ln]
        columns = None
        if rows and not all(_is_number(v) for v in rows[0]):
            header, rows = [v.lower() for v in rows[0]], rows[1:]
            for names in _WAYPOINT_COLUMNS:
                if names[0] in header and names[1] in header:
                    columns = [header.index(n) for n in names if n in header]
                    break
            else:
                raise InputError(f"{what}: its header {header} names none of them")
        widths = sorted({len(r) for r in rows})
        if len(widths) > 1:
            bad = next(i for i, r in enumerate(rows) if len(r) != len(rows[0]))
            raise InputError(
                f"{what}: point {bad} has {len(rows[bad])} values, the first has {len(rows[0])}"
            )
        pts = np.array([[float(v) for v in r] for r in rows], dtype=float)
        if columns is not None and pts.size:
            pts = pts[:, columns]
    except InputError:
        raise
    except (ValueError, TypeError, IndexError) as exc:
        raise InputError(f"{what}: {exc}") from None
    if pts.ndim == 2 and not np.isfinite(pts).all():
        bad = int(np.flatnonzero(~np.isfinite(pts).all(axis=1))[0])
        raise InputError(
            f"waypoints file {path!r}: point {bad} is {pts[bad].tolist()}; expected finite "
            "coordinates (m)"
        )
    return pts


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _with_orientation(arm: Arm, path: TaskPath, quat: Sequence[float] | None) -> TaskPath:
    """``path`` with ``--orientation`` (one unit quaternion, scipy's (x, y, z, w) order) on
    every sample; a pose-task arm needs it, a position-task arm refuses it."""
    pose = getattr(arm, "task", "position") == "pose"
    if quat is None:
        if pose:
            raise InputError(
                f"arm {arm.name!r} has a pose task: give the tool's orientation, --orientation "
                "QX QY QZ QW (a unit quaternion, scalar last; e.g. 1 0 0 0 turns the tool's z "
                "axis down)"
            )
        return path
    if not pose:
        raise InputError(
            f"--orientation: arm {arm.name!r} has a position task (task='position'); only a "
            'pose-task arm (<mmm:arm task="pose">) follows orientations'
        )
    return path.with_orientations(np.asarray(quat, dtype=float))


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


def _strict_float(text: str) -> float:
    """``float(text)`` for a plain decimal number: no ``_`` separators, no complex."""
    t = text.strip()
    if "_" in t or not t:
        raise ValueError(t)
    return float(t)


def number(
    minimum: float | None = None,
    *,
    strict: bool = False,
    finite: bool = True,
    what: str = "a number",
) -> Any:
    """An argparse ``type`` for a strictly parsed float (``1e-3``, ``0.5``; not ``1_000``).

    Args:
        minimum: the smallest valid value (``None``: any).
        strict: the value must be strictly greater than ``minimum``.
        finite: refuse ``inf`` (``nan`` is always refused).
        what: what the value is (for the message), e.g. ``"seconds"``.

    Returns:
        A function ``str -> float`` raising :class:`argparse.ArgumentTypeError`.
    """
    bound = ""
    if minimum is not None:
        bound = f" {'>' if strict else '>='} {minimum:g}"

    def parse(text: str) -> float:
        try:
            value = _strict_float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"invalid value {text!r}: expected {what}{bound}"
            ) from None
        bad = np.isnan(value) or (finite and not np.isfinite(value))
        if minimum is not None and not bad:
            bad = value <= minimum if strict else value < minimum
        if bad:
            raise argparse.ArgumentTypeError(f"invalid value {text!r}: expected {what}{bound}")
        return value

    return parse


def integer(minimum: int = 0, what: str = "an integer") -> Any:
    """An argparse ``type`` for a decimal integer ``>= minimum`` (no ``_``, no ``1.5``).

    Args:
        minimum: the smallest valid value.
        what: what the value is (for the message).

    Returns:
        A function ``str -> int`` raising :class:`argparse.ArgumentTypeError`.
    """

    def parse(text: str) -> int:
        t = text.strip()
        if not (t.lstrip("+-").isdigit() and t.isascii()) or int(t) < minimum:
            raise argparse.ArgumentTypeError(
                f"invalid value {text!r}: expected {what} >= {minimum}"
            )
        return int(t)

    return parse


def _duration(text: str) -> float | str:
    """``--duration``: seconds (> 0) or ``auto``."""
    if text.strip().lower() == "auto":
        return "auto"
    try:
        value = _strict_float(text)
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
    out = check_output(args.out, PLAN_FORMATS, "plan")
    if out.suffix.lower() == ".csv":
        check_output(sidecar_of(out), (".json",), "plan metadata")
    arm = _load_arm(args)
    path = _with_orientation(arm, _make_path(args), args.orientation)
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
            **_floor(args),
        )
    else:
        plan = plan_baseline(arm, path, strategy=args.strategy, seed=args.seed, lam=args.lam)
    plan.save(out)
    ic = np.asarray(plan.compensability, dtype=float)
    ie = np.asarray(plan.energy, dtype=float)
    progress.done(f": mean Ic {np.mean(ic):.4g}, total Ie {np.sum(ie):.4g}")
    side = f" + {sidecar_of(out).name}" if out.suffix.lower() == ".csv" else ""
    _say(
        args,
        f"wrote {out}{side} ({len(path)} samples, strategy {plan.strategy}, arm {arm.hash[:12]})",
    )
    return 0


def _floor(args: argparse.Namespace) -> dict[str, float]:
    """``min_compensability`` when ``--min-compensability`` is given (path optimiser only)."""
    value = getattr(args, "min_compensability", None)
    if value is None:
        return {}
    if args.optimizer != "path":
        raise InputError(
            f"--min-compensability applies to --optimizer path, not {args.optimizer!r} (the "
            "per-sample optimisers follow the paper's objective as printed)"
        )
    return {"min_compensability": float(value)}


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

    out = check_output(args.out, (".urdf", ".xml"), "URDF")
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
    atomic_write_text(out, arm.urdf_xml)
    _say(args, f"wrote {out}: {arm!r}")
    return 0


# ---------------------------------------------------------------------------------- simulate
def _compensation_line(strategy: str, settings: dict) -> str:
    """What the micro cancelled in a simulation (from its strategy and settings)."""
    if strategy in ("none", "fixed"):
        return "none (the micro follows the plan)"
    modes = settings.get("compensated_modes")
    chosen = modes is not None
    if not chosen:
        modes = settings.get("modes")
    if modes is None:
        what = "the measured deflection of every mode"
    else:
        what = f"the first {modes} flexural mode(s)" if modes else "no flexural mode"
    if settings.get("macro_error_cancelled"):
        what += " and the macro joints' tracking error"
    if chosen:
        what += " (kept by the closed-loop stability analysis)"
    return what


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
    out = check_output(args.out, (".npz",), "simulation")
    arm = _load_arm(args)
    plan = _load_plan(args.plan, arm, force=args.force)
    span = float(plan.t[-1] - plan.t[0])
    duration = span if args.duration is None else args.duration
    if duration > span + 1e-9 and not args.hold:
        raise InputError(
            f"--duration {duration:g} s is longer than the plan's {span:g} s; add --hold to hold "
            f"its last configuration, or give --duration <= {span:g}"
        )
    steps = round(duration / args.dt)
    if steps < 10:
        raise InputError(
            f"--dt {args.dt:g} s gives only {steps} step(s) over {duration:g} s; give --dt <= "
            f"{duration / 10:g} s (at least 10 steps)"
        )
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
    sim.save(out)
    progress.done(
        f": tip error rms {sim.tip_error_rms * 1e3:.4g} mm, max {sim.tip_error_max * 1e3:.4g} mm"
    )
    _say(args, f"compensation: {_compensation_line(sim.strategy, sim.settings)}")
    _say(args, f"validity: {sim.validity.get('message', 'not checked')}")
    _say(args, f"wrote {out}")
    return 0


# ---------------------------------------------------------------------------------- view
def cmd_view(args: argparse.Namespace) -> int:
    """``mmm view``: show the arm, a plan and a simulation (live viewer or HTML page).

    Args:
        args: the parsed command line (the arm, ``plan``, ``sim``, ``html``, ``no_open``,
            ``exaggeration``, ``deflection``, ``at`` s, ``no_grid``, ``host``, ``port``,
            ``timeout`` s).

    Returns:
        The exit status, 0 (also after Ctrl-C).

    Raises:
        MmmError: a missing or malformed input, or a plan or simulation of another arm.
    """
    if args.html:
        check_output(args.html, (".html", ".htm"), "page", "--html")
    arm = _load_arm(args)
    plan = _load_plan(args.plan, arm, force=args.force) if args.plan else None
    sim = None
    if args.sim:
        sim = Simulation.load(_existing(args.sim, "simulation file"))
        if sim.arm_hash != arm.hash:
            if not args.force:
                sim.check_arm(arm)
            print(
                f"mmm: warning: simulation {args.sim!r} was made for another arm fingerprint "
                "(used anyway: --force)",
                file=sys.stderr,
            )
            sim = dataclasses.replace(sim, arm_hash=arm.hash)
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
        grid=not args.no_grid,
        host=args.host,
        port=args.port,
        progress=None if args.quiet else progress,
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
        args: the parsed command line (``out``, ``quick``, ``seed``, ``format``).

    Returns:
        The exit status, 0.
    """
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise OutputError(f"--out {str(out)!r} exists and is a file; give a folder")
    parent = next((p for p in out.absolute().parents if p.exists()), Path("/"))
    if not out.exists() and not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"--out {str(out)!r}: folder {str(parent)!r} is not writable")
    if out.is_dir() and not os.access(out, os.W_OK | os.X_OK):
        raise OutputError(f"--out {str(out)!r} is not writable")
    out.mkdir(parents=True, exist_ok=True)
    options: dict[str, Any] = {}
    if args.quick:
        options["quick"] = True
    if args.seed != 0:
        options["seed"] = args.seed
    if args.format != "png":
        options["fmt"] = args.format
    progress = Progress("reproduce", args.quiet)
    if not args.quiet:
        options["progress"] = progress
    reproduce.run(out, **options)
    progress.done()
    _say(args, f"wrote the reproduction into {out}")
    return 0


# ---------------------------------------------------------------------------------- sweep
def cmd_sweep(args: argparse.Namespace) -> int:
    """``mmm sweep``: run a design study (docs/sweep.md) and write its table.

    Args:
        args: the parsed command line (``spec``, ``out``, ``scheduler``, ``workers``,
            ``serial``, ``no_resume``, ``figure``, ``metric``).

    Returns:
        The exit status, 0 (failed tasks are rows of the table, not a failure of the command).

    Raises:
        MmmError: a missing or malformed spec, or a bad ``--out``.
    """
    from . import study as sweeping

    spec = sweeping.load_spec(args.spec)
    scheduler = "serial" if args.serial else args.scheduler
    if args.figure is not None and Path(args.figure).suffix not in (".png", ".pdf", ".svg"):
        raise InputError(f"--figure {args.figure!r}: expected a .png, .pdf or .svg file")
    result = sweeping.sweep(
        spec,
        args.out,
        scheduler=scheduler,
        workers=args.workers,
        resume=not args.no_resume,
        progress=not args.quiet,
    )
    _say(
        args,
        f"sweep {spec.name!r}: {result.ran + result.skipped} tasks ({result.ran} run, "
        f"{result.skipped} already in {args.out}), {len(result.table)} rows, "
        f"{result.failed_rows} failed, {result.wall_time_s:.1f} s on {result.scheduler} "
        f"({result.workers} worker(s)); wrote {args.out}",
    )
    if args.figure is not None:
        sweeping.plot_strategies(result.table, args.metric, args.figure)
        _say(args, f"wrote {args.figure}")
    if args.markdown:
        print(sweeping.strategy_table(result.table, args.metric))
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
  mmm reproduce --out results/ --format pdf --seed 3
  mmm reproduce --out /tmp/quick --quick""",
    "sweep": """examples:
  mmm sweep examples/sweep_robustness.toml --out robustness.parquet --figure robustness.png
  mmm sweep study.toml --out study.csv --workers 2
  mmm sweep study.toml --out study.parquet --scheduler tcp://10.0.0.5:8786
  mmm sweep study.toml --out study.parquet --serial     # no cluster, this process""",
}

_DESCRIPTIONS = {
    "info": "Print the joints, the macro/micro partition, the flexible links (their parameters "
    "and the first natural frequencies) and the reach of an annotated URDF.",
    "plan": "Plan a tip path by task space division (the search for the division point of the "
    "paper's section 2) and write the plan (.json, .npz or .csv, by extension) with the arm's "
    "hash, the settings and mmm's version.",
    "simulate": "Simulate a plan on the flexible (assumed-modes) model of the arm, the micro "
    "compensating the measured deflection in closed loop, and write the simulation (.npz).",
    "view": "Show the arm, a plan and optionally a simulation in meshcat: a live viewer served on "
    "this machine, or a standalone HTML page with --html.",
    "reproduce": "Reproduce the paper's Figs. 1-5, the closed-loop simulation figure and "
    "summary.json (the numbers behind README's tables) into a folder.",
    "sweep": "Run a design study (many plans and simulations, declared in a TOML file: "
    "docs/sweep.md) on a local dask cluster or an existing one, and write one table row per "
    "task and strategy (.parquet or .csv); a rerun skips the tasks already in the table.",
    "list": "List the robot names every command accepts in place of a URDF (bundled arms, "
    "named compositions; with --all the example-robot-data robots for compose).",
    "compose": "Mount a micro arm on a macro arm (URDF files or robot names) and write the "
    "combined annotated URDF.",
}
#: one complete sentence per command for 'mmm --help'
_SUMMARIES = {
    "info": "Print an arm's joints, flexible links and reach.",
    "plan": "Plan a tip path and write the plan file.",
    "simulate": "Simulate a plan on the flexible model.",
    "view": "Show an arm, a plan or a simulation in meshcat.",
    "reproduce": "Reproduce the paper's figures and numbers.",
    "sweep": "Run a design study on a dask cluster and write its table.",
    "list": "List the robot names that every command accepts in place of a URDF.",
    "compose": "Mount a micro arm on a macro arm and write the combined URDF.",
}


class _Formatter(argparse.HelpFormatter):
    """Help with the defaults shown (when there is one worth showing and the text does not
    already say it), wrapped descriptions, and epilogs kept as written (the examples)."""

    def __init__(self, prog: str) -> None:
        super().__init__(prog, max_help_position=30)

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "%(default)" not in text
            and "default" not in text.lower()
            and action.option_strings
            and default is not None
            and default is not False
            and default is not argparse.SUPPRESS
            and action.nargs != 0
        ):
            if text.endswith("."):
                return text[:-1] + " (default: %(default)s)."
            text += " (default: %(default)s)"
        return text

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if text.startswith("examples:"):
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)


def _common(debug_default: Any = argparse.SUPPRESS) -> _Parser:
    p = _Parser(add_help=False)
    if debug_default is not False:  # the sub-commands' own -h
        p.add_argument("-h", "--help", action="help", help="Show this help and exit.")
    p.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        default=debug_default,
        help="Print nothing but errors.",
    )
    p.add_argument(
        "-v",
        "--verbose",
        action="store_true",
        default=debug_default,
        help="Also print the library's log messages (the 'mmm' logger, level debug).",
    )
    p.add_argument(
        "--debug",
        action="store_true",
        default=debug_default,
        help="Show the full traceback on errors.",
    )
    return p


def _arm_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "urdf", metavar="ARM", help="The annotated URDF of the arm, or a robot name (mmm list)."
    )
    p.add_argument("--annotations", metavar="FILE", help="A TOML sidecar with mmm annotations.")
    p.add_argument(
        "--package-dir",
        metavar="DIR",
        action="append",
        help="A folder where package:// meshes resolve (repeatable).",
    )


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line: ``mmm plan: error: ... (see --help)``."""

    def error(self, message: str) -> NoReturn:
        """Print ``message`` on one line and exit with status 2.

        Args:
            message: argparse's message.
        """
        text = " ".join(message.split())
        self.exit(EXIT_USER_ERROR, f"{self.prog}: error: {text} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    """The ``mmm`` argument parser with its sub-commands.

    Returns:
        The parser; each sub-command sets ``func`` to its ``cmd_*`` function.
    """
    parser: argparse.ArgumentParser = _Parser(
        prog="mmm",
        parents=[_common(False)],
        description="mmm: flexible macro-micro manipulators on Pinocchio (plan, simulate, view, "
        "reproduce the paper).",
        epilog="Run 'mmm COMMAND --help' for a command's options and examples.",
        formatter_class=_Formatter,
        add_help=False,
    )
    parser.add_argument("-h", "--help", action="help", help="Show this help and exit.")
    parser.add_argument(
        "--version",
        action="version",
        version=f"mmm {__version__}",
        help="Show the version and exit.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    common = _common()

    def add(name: str) -> argparse.ArgumentParser:
        return sub.add_parser(
            name,
            parents=[common],
            help=_SUMMARIES[name],
            description=_DESCRIPTIONS[name],
            epilog=_EXAMPLES[name],
            formatter_class=_Formatter,
            add_help=False,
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
        type=number(what="metres"),
        metavar="C",
        help="The circle's centre CX CY [CZ] (m); needs --start.",
    )
    g.add_argument(
        "--start",
        nargs="+",
        type=number(what="metres"),
        metavar="S",
        help="The circle's first point SX SY [SZ] (m).",
    )
    g.add_argument(
        "--orientation",
        type=number(what="a quaternion component"),
        nargs=4,
        metavar=("QX", "QY", "QZ", "QW"),
        help="The tool's orientation on every sample, a unit quaternion in scipy's order (x, y, "
        "z, w), world from tip frame; pose-task arms only (docs/pose.md).",
    )
    g.add_argument(
        "--turns",
        type=number(0, strict=True, what="revolutions"),
        default=1.0,
        help="Revolutions of the circle.",
    )
    g.add_argument(
        "--line",
        nargs="+",
        type=number(what="metres"),
        metavar="X",
        help="A straight line X0 Y0 X1 Y1 (or 6 numbers in 3-D), m.",
    )
    g.add_argument(
        "--waypoints",
        metavar="FILE",
        help="A polyline through the points of FILE (CSV or whitespace 'x y [z]' lines, or "
        "JSON [[x, y], ...]), m.",
    )
    g.add_argument(
        "--samples",
        type=integer(2, "a sample count"),
        default=None,
        help="Samples along the path (default: 120; for --waypoints, the points as given).",
    )
    g.add_argument(
        "--duration",
        type=_duration,
        default=4.0,
        metavar="SECONDS|auto",
        help="The path's duration in seconds (default: %(default)s), or 'auto': the shortest "
        "that respects the joint limits.",
    )
    g.add_argument(
        "--time-law",
        choices=paths.TIME_LAWS,
        default="s-curve",
        help="How the samples are placed along the path in time, one of %(choices)s "
        "(default: %(default)s, which starts and ends the motion at rest).",
    )
    o = p.add_argument_group("planner")
    o.add_argument(
        "--a1",
        type=number(0, what="a weight"),
        default=1.0,
        help="The weight a1 of compensability Ic.",
    )
    o.add_argument(
        "--a2", type=number(0, what="a weight"), default=1.0, help="The weight a2 of energy Ie."
    )
    o.add_argument(
        "--lam",
        type=number(0, strict=True, what="a scale"),
        default=2.5,
        help="The energy scale lambda of eq. (33).",
    )
    o.add_argument("--seed", type=integer(0, "a seed"), default=0, help="The random seed.")
    o.add_argument(
        "--optimizer",
        choices=OPTIMIZERS,
        default="path",
        help="The division-point optimiser, one of %(choices)s (default: %(default)s): path "
        "optimises the whole path at once; ga is the paper's genetic algorithm, sample by "
        "sample; grid an exhaustive grid; de differential evolution.",
    )
    o.add_argument(
        "--population",
        type=integer(2, "a population"),
        metavar="N",
        help="The GA population per sample (default: the optimiser's).",
    )
    o.add_argument(
        "--generations",
        type=integer(1, "a generation count"),
        metavar="N",
        help="The GA generations per sample (default: the optimiser's).",
    )
    o.add_argument(
        "--bits",
        type=integer(1, "a bit count"),
        metavar="N",
        help="The grid bits per division coordinate (default: the optimiser's).",
    )
    o.add_argument(
        "--min-compensability",
        type=number(0, what="a fraction"),
        metavar="F",
        help="With --optimizer path: every sample keeps at least this fraction of the best "
        f"compensability of its division region (default: {DEFAULT_MIN_COMPENSABILITY}; 0: "
        "no floor).",
    )
    o.add_argument(
        "--strategy",
        choices=("full", "fixed", "tip"),
        default="full",
        help="The planning strategy, one of %(choices)s (default: %(default)s): full is task "
        "space division; fixed and tip are the baselines of Fig. 5 (micro held fixed; division "
        "point on the tip).",
    )
    lim = p.add_argument_group("joint limits (checked on the planned motion)")
    lim.add_argument(
        "--max-velocity",
        type=number(0, strict=True, finite=False, what="rad/s"),
        default=None,
        metavar="RAD_S",
        help="The velocity limit of every joint, rad/s (default: the URDF's <limit velocity>).",
    )
    lim.add_argument(
        "--max-acceleration",
        type=number(0, strict=True, finite=False, what="rad/s^2"),
        default=DEFAULT_MAX_ACCELERATION,
        metavar="RAD_S2",
        help="The acceleration limit of every joint, rad/s^2.",
    )
    lim.add_argument(
        "--no-limit-check",
        action="store_true",
        help="Write the plan even when it breaks a joint limit.",
    )
    p.add_argument(
        "--out", required=True, metavar="FILE", help="The plan file to write: .json, .npz or .csv."
    )
    p.set_defaults(func=cmd_plan)

    p = add("list")
    p.add_argument("--all", action="store_true", help="Also list the example-robot-data robots.")
    p.set_defaults(func=cmd_list)

    p = add("compose")
    p.add_argument("macro", help="The macro: a URDF file or a robot name (e.g. ur5).")
    p.add_argument("micro", help="The micro: a URDF file or a robot name (e.g. micro_3dof).")
    p.add_argument("mount", help="The macro link (or joint) the micro's root is mounted on.")
    p.add_argument(
        "--replace",
        action="store_true",
        help="Replace the mount joint and everything outboard of it by the micro.",
    )
    p.add_argument(
        "--xyz",
        nargs=3,
        type=number(what="metres"),
        default=[0.0, 0.0, 0.0],
        metavar="M",
        help="The micro root's position relative to the mount, m.",
    )
    p.add_argument(
        "--rpy",
        nargs=3,
        type=number(what="radians"),
        default=[0.0, 0.0, 0.0],
        metavar="RAD",
        help="The micro root's roll, pitch and yaw relative to the mount, rad.",
    )
    p.add_argument("--prefix", default="", help="A prefix for the micro's link and joint names.")
    p.add_argument(
        "--annotations", metavar="FILE", help="A TOML sidecar (or a bundled sidecar's name)."
    )
    p.add_argument(
        "--package-dir", metavar="DIR", action="append", help="A folder of meshes (repeatable)."
    )
    p.add_argument("--out", required=True, metavar="FILE", help="The combined URDF to write.")
    p.set_defaults(func=cmd_compose)

    p = add("simulate")
    _arm_args(p)
    p.add_argument("plan", metavar="PLAN", help="A plan file written by 'mmm plan'.")
    p.add_argument(
        "--strategy",
        choices=("full", "none", "fixed", "tip"),
        default="full",
        help="The micro's compensation strategy, one of %(choices)s (default: %(default)s).",
    )
    p.add_argument(
        "--dt",
        type=number(0, strict=True, what="seconds"),
        default=1e-3,
        help="The control time step, s.",
    )
    p.add_argument(
        "--integrator",
        choices=("rk4-extrapolated", "rk4", "rk4-frozen-mass"),
        default="rk4-extrapolated",
        help="The fixed-step integrator, one of %(choices)s (default: %(default)s; rk4 is the "
        "tightest).",
    )
    p.add_argument(
        "--duration",
        type=number(0, strict=True, what="seconds"),
        default=None,
        help="The simulated time, s (default: the plan's span; a longer one needs --hold).",
    )
    p.add_argument(
        "--hold",
        action="store_true",
        help="Past the plan's last sample, hold its configuration (needed for a longer "
        "--duration).",
    )
    p.add_argument(
        "--validity",
        choices=VALIDITY_MODES,
        default="error",
        help="What to do when a link leaves the model's small-deflection range: error (the "
        "default: exit 2 saying when and how far), warn (write the simulation, marked invalid) "
        "or off.",
    )
    p.add_argument(
        "--feedforward",
        action="store_true",
        help="Add the model's predicted deflection as feed-forward of the micro correction.",
    )
    p.add_argument(
        "--out", required=True, metavar="FILE", help="The simulation file to write (.npz)."
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="Use a plan made for another arm (or whose joints leave its path), with a warning.",
    )
    p.set_defaults(func=cmd_simulate)

    p = add("view")
    _arm_args(p)
    p.add_argument("plan", metavar="PLAN", nargs="?", help="A plan file (optional).")
    p.add_argument("--sim", metavar="FILE", help="A simulation file written by 'mmm simulate'.")
    p.add_argument(
        "--html",
        metavar="FILE",
        help="Write a standalone HTML page instead of serving a live viewer.",
    )
    p.add_argument("--no-open", action="store_true", help="Do not open a browser.")
    p.add_argument(
        "--force",
        action="store_true",
        help="Use a plan or simulation made for another arm, with a warning.",
    )
    p.add_argument(
        "--exaggeration",
        type=number(0, what="a display factor"),
        default=None,
        metavar="FACTOR",
        help="The display factor of the deflections (default: automatic, shown on the page).",
    )
    p.add_argument(
        "--deflection",
        choices=("auto", "quasi-static", "none"),
        default="auto",
        help="The deflections drawn for a plan, one of %(choices)s (default: auto, the "
        "simulation's, else the quasi-static deflection of the planned motion).",
    )
    p.add_argument(
        "--at",
        type=number(0, what="seconds"),
        default=None,
        metavar="SECONDS",
        help="Show this moment of the motion, paused (default: play from the start).",
    )
    p.add_argument(
        "--no-grid",
        action="store_true",
        help="Hide the floor grid and the world axes.",
    )
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="Live viewer: the address the server listens on; 0.0.0.0 makes it reachable from "
        "other machines.",
    )
    p.add_argument(
        "--port",
        type=int,
        default=None,
        help="Live viewer: the web port (default: the first free one from 7000).",
    )
    p.add_argument(
        "--timeout",
        type=number(0, what="seconds"),
        default=None,
        metavar="SECONDS",
        help="Live viewer: stop the server after this many seconds (default: at Ctrl-C).",
    )
    p.set_defaults(func=cmd_view)

    p = add("reproduce")
    p.add_argument("--out", required=True, metavar="DIR", help="The output folder.")
    p.add_argument(
        "--quick",
        action="store_true",
        help="Fewer samples and generations, no closed-loop part (a smoke run of a few seconds).",
    )
    p.add_argument("--seed", type=int, default=0, help="The random seed of the planning.")
    p.add_argument(
        "--format",
        choices=reproduce.FIGURE_FORMATS,
        default="png",
        help="The figures' file format, one of %(choices)s (default: %(default)s).",
    )
    p.set_defaults(func=cmd_reproduce)

    p = add("sweep")
    p.add_argument("spec", metavar="SPEC.toml", help="The study, a TOML file (docs/sweep.md).")
    p.add_argument(
        "--out",
        required=True,
        metavar="FILE",
        help="The results table to write (.parquet or .csv).",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="The address of a running dask scheduler (default: a local cluster of one "
        "process per core).",
    )
    p.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="The number of worker processes of the local cluster (default: the cores).",
    )
    p.add_argument(
        "--serial", action="store_true", help="Run every task in this process, without a cluster."
    )
    p.add_argument(
        "--no-resume", action="store_true", help="Rerun every task, even those already in --out."
    )
    p.add_argument(
        "--figure",
        metavar="FILE",
        help="Also draw boxplots of --metric per strategy (.png, .pdf or .svg).",
    )
    p.add_argument(
        "--markdown",
        action="store_true",
        help="Print --metric per strategy as a Markdown table.",
    )
    p.add_argument(
        "--metric",
        default="tip_error_rms_m",
        help="The metric of --figure and --markdown (a column of the table).",
    )
    p.set_defaults(func=cmd_sweep)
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
    _setup_logging(args)
    if args.command is None:
        parser.print_help()
        return EXIT_USER_ERROR
    if args.command == "plan" and args.samples is None and args.waypoints is None:
        args.samples = 120
    try:
        status = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed stdout shows here, inside the error handling
        return status
    except InternalError as exc:
        if args.debug:
            raise
        return _bug(exc)
    except BrokenPipeError:  # stdout closed by its reader (``mmm info | head -1``): quiet
        _silence_stdout()
        return 0
    except (MmmError, OSError) as exc:  # the input's or the machine's problem, not mmm's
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
