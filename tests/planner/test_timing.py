"""Joint motion of a plan (mmm.planner.timing): splines, peaks, limits, minimum durations."""

from __future__ import annotations

import json

import numpy as np
import pytest

import mmm
from mmm.errors import InputError, LimitError
from mmm.planner import timing
from mmm.planner.timing import (
    DEFAULT_MAX_ACCELERATION,
    MotionProfile,
    check_limits,
    joint_spline,
    limit_violations,
    minimum_duration,
    motion_profile,
)

URDF_VELOCITY_LIMITS = [3.0, 3.0, 6.0, 6.0]  # paper_4dof.urdf, <limit velocity=...>


@pytest.fixture(scope="module")
def arm() -> mmm.Arm:
    return mmm.load(mmm.bundled("paper_4dof.urdf"))


@pytest.fixture(scope="module")
def reference(arm) -> mmm.Plan:
    """The reproduction circle with the minimum-jerk law, planned by the paper's GA on its grid
    (no off-grid refinement: its zig-zag peaks make the limits bite)."""
    path = mmm.paths.circle(
        (0.6, 0.3), (0.6, 0.05), samples=120, duration=4.0, time_law="minimum-jerk"
    )
    return mmm.plan(arm, path, seed=0, optimizer="ga", refine=False, check_limits=False)


def _fd_peaks(t, q, at_rest, per_interval=1000):
    """Peak |velocity| and |acceleration| (and their times) from central differences of the
    spline's *positions* on a dense grid that contains the samples: independent of the
    module's closed-form peak search."""
    spline = joint_spline(t, q, at_rest)
    frac = np.arange(per_interval) / per_interval
    td = np.concatenate([(t[:-1, None] + np.diff(t)[:, None] * frac).ravel(), t[-1:]])
    h = 1e-4 * float(np.min(np.diff(t)))  # the spline extrapolates its end pieces
    qm, q0, qp = spline(td - h), spline(td), spline(td + h)
    v = np.abs(qp - qm) / (2 * h)
    a = np.abs(qp - 2 * q0 + qm) / h**2
    iv, ia = np.argmax(v, axis=0), np.argmax(a, axis=0)
    cols = np.arange(q.shape[1])
    return v[iv, cols], td[iv], a[ia, cols], td[ia]


# ------------------------------------------------------------------ velocity limits in the URDF
def test_velocity_limits_are_read_from_the_urdf(arm, paper_xml):
    assert [j.velocity_limit for j in arm.joints] == URDF_VELOCITY_LIMITS
    # velocity="0" is the URDF's "no limit": inf
    xml = paper_xml.replace('velocity="3"', 'velocity="0"', 1)
    assert xml != paper_xml
    other = mmm.load(xml)
    assert other.joints[0].velocity_limit == np.inf
    assert [j.velocity_limit for j in other.joints[1:]] == URDF_VELOCITY_LIMITS[1:]


# ------------------------------------------------------------------ at rest
def test_minimum_jerk_plan_starts_and_ends_at_rest(reference):
    plan = reference
    assert plan.path.params["time_law"] == "minimum-jerk" and plan.at_rest
    peak = plan.peak_velocity
    dt = np.diff(plan.t)
    # finite differences of the planned samples: the first and last steps barely move
    first = np.abs(plan.q[1] - plan.q[0]) / dt[0]
    last = np.abs(plan.q[-1] - plan.q[-2]) / dt[-1]
    assert np.all(first < 1e-2 * peak) and np.all(last < 1e-2 * peak)
    # the spline: zero velocity at both ends (finite differences of its positions)
    spline = joint_spline(plan.t, plan.q, at_rest=True)
    eps = 1e-6
    T = plan.t[-1]
    assert np.all(np.abs(spline(eps) - spline(0.0)) / eps < 1e-6 * peak)
    assert np.all(np.abs(spline(T) - spline(T - eps)) / eps < 1e-6 * peak)
    assert np.allclose(plan.velocities[[0, -1]], 0.0, rtol=0, atol=1e-15)
    # it interpolates the samples and is C2 (accelerations continuous across the samples)
    assert np.allclose(spline(plan.t), plan.q, atol=1e-12)
    h = 1e-5 * dt[0]
    k = plan.t[1:-1]
    acc = lambda x: (spline(x + h) - 2 * spline(x) + spline(x - h)) / h**2  # noqa: E731
    jump = np.abs(acc(k + 2 * h) - acc(k - 2 * h))
    assert np.max(jump) < 1e-3 * np.max(plan.peak_acceleration)


@pytest.mark.parametrize("law", ["s-curve", "minimum-jerk"])
@pytest.mark.parametrize(
    "make",
    [
        lambda law: mmm.paths.circle((0.6, 0.3), (0.6, 0.05), samples=60, time_law=law),
        lambda law: mmm.paths.circle(
            (0.8, -0.2), (0.8, -0.05), samples=50, duration=3.0, time_law=law
        ),
        lambda law: mmm.paths.line((0.3, -0.4), (0.9, 0.5), samples=40, time_law=law),
    ],
)
def test_default_plans_start_and_end_at_rest_and_respect_their_limits(arm, law, make):
    """``mmm.plan`` with its defaults (whole-path optimiser) on paths of both at-rest laws:
    zero joint velocity at both ends, and every limit it was given respected (the URDF's
    velocities, the default acceleration, and tighter ones given explicitly)."""
    path = make(law)
    plan = mmm.plan(arm, path, seed=0)
    assert plan.at_rest and np.allclose(plan.velocities[[0, -1]], 0.0, atol=1e-15)
    vmax = np.array(URDF_VELOCITY_LIMITS)
    assert np.all(plan.peak_velocity <= vmax) and np.all(
        plan.peak_acceleration <= DEFAULT_MAX_ACCELERATION
    )
    tight = 0.9 * plan.peak_acceleration.max()
    with pytest.raises(mmm.LimitError) as info:
        mmm.plan(arm, path, seed=0, max_acceleration=tight)
    assert info.value.kind == "acceleration" and info.value.value > tight
    auto = mmm.plan(arm, path, seed=0, duration="auto", max_acceleration=tight)
    assert auto.path.duration > path.duration  # slower, to respect the tighter limit
    assert np.all(auto.peak_acceleration <= tight * (1 + 1e-9))
    assert np.allclose(auto.q, plan.q)  # the same geometry, retimed


def test_constant_law_plan_is_not_at_rest(arm):
    path = mmm.paths.circle((0.6, 0.3), (0.6, 0.05), samples=30, duration=2.0, time_law="constant")
    plan = mmm.plan(arm, path, seed=0, generations=20)
    assert not plan.at_rest and not plan.profile.at_rest
    # not-a-knot: the ends move, as the samples do
    first = (plan.q[1] - plan.q[0]) / (plan.t[1] - plan.t[0])
    assert np.max(np.abs(plan.velocities[0])) > 0.5 * np.max(np.abs(first))


# ------------------------------------------------------------------ peaks
def test_peaks_match_finite_differences_of_the_reference(reference):
    pr = reference.profile
    v, tv, a, ta = _fd_peaks(reference.t, reference.q, at_rest=True)
    assert np.allclose(pr.peak_velocity, v, rtol=1e-6)
    assert np.allclose(pr.peak_acceleration, a, rtol=5e-4)
    assert np.allclose(pr.peak_velocity_time, tv, rtol=0, atol=1e-4)
    assert np.allclose(pr.peak_acceleration_time, ta, rtol=0, atol=1e-9)  # at samples
    # the peaks are between the samples too, and no dense evaluation finds more
    spline = joint_spline(reference.t, reference.q, True)
    dense = np.linspace(reference.t[0], reference.t[-1], 20 * (len(reference) - 1) + 1)
    assert np.all(pr.peak_velocity >= np.abs(spline(dense, 1)).max(axis=0) - 1e-12)
    assert np.all(pr.peak_acceleration >= np.abs(spline(dense, 2)).max(axis=0) - 1e-12)
    assert np.any(pr.peak_velocity > np.abs(pr.qd).max(axis=0) * (1 + 1e-9))
    assert reference.peak_velocity is pr.peak_velocity
    assert reference.peak_acceleration is pr.peak_acceleration
    assert reference.velocities.shape == reference.q.shape


def test_peaks_of_a_sinusoid():
    """Known answer: q_j = A_j sin(w t) has peak velocity A_j w and acceleration A_j w^2."""
    t = np.linspace(0.0, 4.0, 401)
    amp = np.array([0.5, 1.0, 0.2, 2.0])
    w = 2 * np.pi / 1.6
    q = np.sin(w * t)[:, None] * amp
    pr = motion_profile(t, q, at_rest=False)
    assert isinstance(pr, MotionProfile) and pr.qd.shape == q.shape == pr.qdd.shape
    assert np.allclose(pr.peak_velocity, amp * w, rtol=1e-5)
    assert np.allclose(pr.peak_acceleration, amp * w**2, rtol=1e-3)
    assert np.allclose(pr.qd, np.cos(w * t)[:, None] * amp * w, rtol=0, atol=1e-3 * w)
    # |cos| peaks at t = 0, 0.8, 1.6, ...; |sin| at 0.4, 1.2, ...
    assert np.allclose((pr.peak_velocity_time / 0.8 + 0.5) % 1 - 0.5, 0, atol=1e-2)
    assert np.allclose(((pr.peak_acceleration_time - 0.4) / 0.8 + 0.5) % 1 - 0.5, 0, atol=1e-2)


def test_time_scaling_is_exact(reference):
    """Samples retimed by s: velocities / s, accelerations / s^2 (both end conditions)."""
    for at_rest in (True, False):
        a = motion_profile(reference.t, reference.q, at_rest)
        b = motion_profile(2.5 * reference.t, reference.q, at_rest)
        assert np.allclose(b.peak_velocity, a.peak_velocity / 2.5, rtol=1e-12)
        assert np.allclose(b.peak_acceleration, a.peak_acceleration / 2.5**2, rtol=1e-12)
        assert np.allclose(b.peak_velocity_time, 2.5 * a.peak_velocity_time, rtol=1e-12)


# ------------------------------------------------------------------ DEFAULT_MAX_ACCELERATION
def test_default_plan_respects_the_defaults_with_a_margin(arm):
    """The reproduction circle planned with the defaults (whole path, s-curve): the
    DEFAULT_MAX_ACCELERATION case of its docstring."""
    path = mmm.paths.circle((0.6, 0.3), (0.6, 0.05), samples=120, duration=4.0)
    reference = mmm.plan(arm, path, seed=0)
    pr = reference.profile
    assert np.all(pr.peak_acceleration < 0.75 * DEFAULT_MAX_ACCELERATION)
    assert np.all(pr.peak_velocity < 0.75 * np.array(URDF_VELOCITY_LIMITS))
    assert limit_violations(arm, pr) == []
    assert isinstance(check_limits(arm, reference.t, reference.q, True), MotionProfile)
    # and it has room: the minimum duration is below its 4 s
    assert minimum_duration(arm, reference.t, reference.q, True) < 0.9 * reference.path.duration


# ------------------------------------------------------------------ limit violations
def test_limit_violations_against_finite_differences(arm, reference):
    v, tv, a, ta = _fd_peaks(reference.t, reference.q, at_rest=True)
    # limits straddling the (independently computed) peaks: joints 0 and 2 break the
    # velocity limit, joints 1 and 3 the acceleration limit, the others pass
    vmax = v * np.array([0.8, 1.2, 0.5, 1.1])
    amax = a * np.array([1.3, 0.9, 2.0, 0.6])
    found = limit_violations(arm, reference.profile, max_velocity=vmax, max_acceleration=amax)
    names = arm.joint_names
    expected = {(names[0], "velocity"), (names[2], "velocity")}
    expected |= {(names[1], "acceleration"), (names[3], "acceleration")}
    assert {(x.joint, x.kind) for x in found} == expected
    for x in found:
        j = names.index(x.joint)
        ref, when, lim = (v, tv, vmax) if x.kind == "velocity" else (a, ta, amax)
        assert x.value == pytest.approx(ref[j], rel=5e-4)
        assert x.limit == lim[j] and abs(x.time - when[j]) < 1e-4
        assert x.ratio > 1
    # worst first: ratios 2 (joint 2 velocity), 1/0.6, 1.25, 1/0.9
    ratios = [x.ratio for x in found]
    assert ratios == sorted(ratios, reverse=True)
    assert (found[0].joint, found[0].kind) == (names[2], "velocity")
    assert found[0].ratio == pytest.approx(2.0, rel=1e-3)


def test_limit_violations_scalar_and_urdf_limits(arm, reference):
    pr = reference.profile
    # None: the URDF's limits (3, 3, 6, 6 rad/s), which the reference respects
    assert limit_violations(arm, pr, max_velocity=None, max_acceleration=np.inf) == []
    # one number for every joint: 1.2 rad/s is below the peaks of joints 0, 1 and 3
    found = limit_violations(arm, pr, max_velocity=1.2, max_acceleration=np.inf)
    expected = {arm.joint_names[j] for j in np.flatnonzero(pr.peak_velocity > 1.2)}
    assert {x.joint for x in found} == expected and len(expected) >= 2
    assert all(x.kind == "velocity" and x.limit == 1.2 for x in found)
    found = limit_violations(arm, pr, max_velocity=np.inf, max_acceleration=50.0)
    expected = {arm.joint_names[j] for j in np.flatnonzero(pr.peak_acceleration > 50.0)}
    assert {x.joint for x in found} == expected and expected


# ------------------------------------------------------------------ minimum duration
@pytest.mark.parametrize(
    "limits",
    [
        {},  # URDF velocity limits, default acceleration: acceleration-bound here
        {"max_velocity": 0.5, "max_acceleration": np.inf},  # velocity-bound
        {"max_velocity": [0.9, 0.8, 2.0, 1.0], "max_acceleration": [30, 30, 60, 100]},
    ],
)
def test_minimum_duration_is_tight(arm, reference, limits):
    t, q = reference.t, reference.q
    T = reference.path.duration
    t_min = minimum_duration(arm, t, q, True, **limits)
    assert t_min > 0
    scaled = t * (t_min / T)
    pr = motion_profile(scaled, q, True)
    vmax = timing._limits(arm, limits.get("max_velocity"), "max_velocity")
    amax = timing._limits(
        arm, limits.get("max_acceleration", DEFAULT_MAX_ACCELERATION), "max_acceleration"
    )
    worst = max(np.max(pr.peak_velocity / vmax), np.max(pr.peak_acceleration / amax))
    assert worst == pytest.approx(1.0, abs=1e-9)
    assert limit_violations(arm, pr, **limits) == []
    check_limits(arm, scaled, q, True, **limits)
    # slightly shorter breaks a limit
    shorter = t * (t_min * (1 - 1e-6) / T)
    assert limit_violations(arm, motion_profile(shorter, q, True), **limits)
    with pytest.raises(LimitError):
        check_limits(arm, shorter, q, True, **limits)
    # scaling the sample times is retiming the path with the same law
    assert np.allclose(reference.path.retimed(t_min).t, scaled, rtol=1e-12, atol=1e-15)
    assert np.allclose(reference.path.retimed(t_min).points, reference.path.points, atol=1e-15)


def test_minimum_duration_of_a_motion_at_rest_is_zero(arm):
    t = np.linspace(0, 1, 5)
    assert minimum_duration(arm, t, np.ones((5, 4)), True) == 0.0


# ------------------------------------------------------------------ LimitError
def test_limit_error_names_the_worst_violation(arm, reference):
    t, q = reference.t, reference.q
    pr = reference.profile
    with pytest.raises(LimitError) as info:
        check_limits(arm, t, q, True, max_velocity=1.0, max_acceleration=np.inf)
    e = info.value
    j = int(np.argmax(pr.peak_velocity))  # the worst ratio with one limit for every joint
    t_min = minimum_duration(arm, t, q, True, max_velocity=1.0, max_acceleration=np.inf)
    assert (e.joint, e.kind, e.limit) == (arm.joint_names[j], "velocity", 1.0)
    assert e.value == pytest.approx(pr.peak_velocity[j], rel=1e-12)
    assert e.time == pytest.approx(pr.peak_velocity_time[j], rel=1e-12)
    assert e.minimum_duration == pytest.approx(t_min, rel=1e-12)
    assert t_min == pytest.approx(4.0 * pr.peak_velocity[j], rel=1e-12)
    msg = str(e)
    assert "\n" not in msg
    assert msg.startswith(f"joint {arm.joint_names[j]!r} reaches {pr.peak_velocity[j]:.3g} rad/s")
    assert f"at t = {pr.peak_velocity_time[j]:.3g} s" in msg
    assert "above its velocity limit 1 rad/s" in msg
    stated = float(msg.split("at least ")[1].split(" s")[0])
    assert t_min <= stated <= t_min * 1.01  # rounded up: a duration that is safe to plan
    assert "duration='auto'" in msg
    assert "more violations" in msg  # three joints break 1 rad/s
    assert isinstance(e, mmm.MmmError) and isinstance(e, ValueError)


def test_limit_error_for_accelerations(arm, reference):
    t, q = reference.t, reference.q
    pr = reference.profile
    amax = 0.5 * float(pr.peak_acceleration.max())
    with pytest.raises(LimitError) as info:
        check_limits(arm, t, q, True, max_velocity=np.inf, max_acceleration=amax)
    e = info.value
    j = int(np.argmax(pr.peak_acceleration))
    assert (e.joint, e.kind) == (arm.joint_names[j], "acceleration")
    assert "rad/s^2" in str(e) and "acceleration limit" in str(e)
    assert e.minimum_duration == pytest.approx(4.0 * np.sqrt(2.0), rel=1e-12)
    assert "at least 5.66 s" in str(e)  # 4 sqrt(2) = 5.657 rounded up


# ------------------------------------------------------------------ Plan
def test_plan_profile_survives_save_and_load(reference, tmp_path):
    for ext in (".json", ".npz", ".csv"):
        back = mmm.Plan.load(reference.save(tmp_path / f"plan{ext}"))
        assert back.at_rest
        assert np.allclose(back.peak_velocity, reference.peak_velocity, rtol=1e-12)
        assert np.allclose(back.peak_acceleration, reference.peak_acceleration, rtol=1e-9)
    d = json.loads((tmp_path / "plan.json").read_text())
    assert "profile" not in d and "velocities" not in d  # the file format is unchanged


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    "t, q",
    [
        (np.array([0.0]), np.zeros((1, 4))),  # one sample
        (np.array([0.0, 1.0, 1.0]), np.zeros((3, 4))),  # not increasing
        (np.array([0.0, 1.0, 2.0]), np.zeros((2, 4))),  # one row per time
        (np.array([0.0, 1.0, 2.0]), np.zeros(3)),  # not (N, n)
        (np.array([0.0, np.nan, 2.0]), np.zeros((3, 4))),
        (np.array([0.0, 1.0, 2.0]), np.full((3, 4), np.inf)),
        ("abc", np.zeros((3, 4))),
    ],
)
def test_bad_samples_raise(arm, t, q):
    for call in (
        lambda: joint_spline(t, q, True),
        lambda: motion_profile(t, q, False),
        lambda: minimum_duration(arm, t, q, True),
        lambda: check_limits(arm, t, q, True),
    ):
        with pytest.raises(InputError):
            call()


@pytest.mark.parametrize(
    "limits, match",
    [
        ({"max_velocity": -1.0}, "positive"),
        ({"max_velocity": 0.0}, "positive"),
        ({"max_velocity": np.nan}, "positive"),
        ({"max_velocity": [1.0, 2.0]}, r"\(4,\)"),
        ({"max_velocity": "fast"}, "positive number"),
        ({"max_acceleration": [1.0, 2.0, 3.0, -4.0]}, "positive"),
        ({"max_acceleration": None}, "max_acceleration"),
        ({"max_acceleration": np.ones((2, 2))}, "shape"),
    ],
)
def test_bad_limits_raise(arm, reference, limits, match):
    with pytest.raises(InputError, match=match):
        limit_violations(arm, reference.profile, **limits)
    with pytest.raises(InputError, match=match):
        minimum_duration(arm, reference.t, reference.q, True, **limits)


def test_profile_of_another_arm_raises(arm):
    t = np.linspace(0, 1, 4)
    pr = motion_profile(t, np.zeros((4, 3)), True)
    with pytest.raises(InputError, match="3 joints"):
        limit_violations(arm, pr)
    with pytest.raises(InputError, match="MotionProfile"):
        limit_violations(arm, "profile")  # type: ignore[arg-type]
