"""Task paths (mmm.paths) and the reachability check."""

from __future__ import annotations

import numpy as np
import pytest

import mmm
from mmm.errors import PathError


def test_circle_geometry():
    c, s = np.array([0.8, 0.3]), np.array([0.8, 0.05])
    # uniform angular speed is the "constant" time law (the default is minimum-jerk)
    path = mmm.paths.circle(center=c, start=s, samples=61, duration=3.0, time_law="constant")
    r = np.linalg.norm(path.points - c, axis=1)
    assert np.allclose(r, 0.25, atol=1e-15)
    assert np.allclose(path.points[0], s) and np.allclose(path.points[-1], s)
    assert np.allclose(np.diff(path.t), 3.0 / 60) and path.duration == pytest.approx(3.0)
    # counter-clockwise: positive cross product of consecutive radius vectors
    v = path.points - c
    assert np.all(v[:-1, 0] * v[1:, 1] - v[:-1, 1] * v[1:, 0] > 0)
    # constant angular step: equal chords
    chords = np.linalg.norm(np.diff(path.points, axis=0), axis=1)
    assert np.ptp(chords) < 1e-12
    half = mmm.paths.circle(c, s, samples=11, turns=-0.5)
    assert np.allclose(half.points[-1], c + (c - s))  # opposite point after half a turn


def test_spatial_circle_in_plane_of_normal():
    n = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    c = np.array([0.5, 0.1, 0.4])
    start = c + 0.2 * np.array([0.0, 0.0, 1.0])
    path = mmm.paths.circle(c, start, samples=40, normal=n)
    assert np.allclose((path.points - c) @ n, 0, atol=1e-15)
    assert np.allclose(np.linalg.norm(path.points - c, axis=1), 0.2)
    with pytest.raises(PathError, match="perpendicular"):
        mmm.paths.circle(c, c + np.array([0.2, 0, 0]), normal=n)


def test_line_and_waypoints():
    # uniform speed is the "constant" time law (the default is minimum-jerk)
    line = mmm.paths.line([0.2, 0.3], [0.8, -0.1], samples=7, duration=1.5, time_law="constant")
    d = np.diff(line.points, axis=0)
    assert np.allclose(d, d[0]) and np.allclose(line.points[-1], [0.8, -0.1])
    wp = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]])
    path = mmm.paths.waypoints(wp, samples=31, time_law="constant")
    seg = np.linalg.norm(np.diff(path.points, axis=0), axis=1)
    assert np.allclose(seg, 3.0 / 30)  # constant speed: total length 3 m
    assert np.allclose(path.points[[0, -1]], wp[[0, -1]])
    raw = mmm.paths.waypoints(wp, time_law="constant")
    assert np.array_equal(raw.points, wp) and np.allclose(raw.t, [0.0, 1.0, 2.0])


@pytest.mark.parametrize(
    "call",
    [
        lambda: mmm.paths.circle([0, 0], [0, 0]),
        lambda: mmm.paths.circle([0, 0], [1, 0], samples=1),
        lambda: mmm.paths.circle([0, 0], [1, 0], duration=-1),
        lambda: mmm.paths.circle([0, 0], [1, 0, 0]),
        lambda: mmm.paths.line([0, 0], [np.nan, 0]),
        lambda: mmm.paths.waypoints([[0, 0]]),
        lambda: mmm.Path(np.zeros((3, 2)), np.array([0.0, 1.0, 1.0])),
    ],
)
def test_bad_paths_raise(call):
    with pytest.raises(PathError) as info:
        call()
    assert isinstance(info.value, mmm.MmmError) and isinstance(info.value, ValueError)


def test_paper_literal_circle_refused(paper_arm):
    path = mmm.paths.circle(center=(1.1, 0.5), start=(1.1, 0.0), samples=120)
    reach = 0.5 + 0.5 + 0.16 + 0.16
    dist = np.linalg.norm(path.points, axis=1)
    first = int(np.argmax(dist > reach))  # independent: first sample beyond the total reach
    with pytest.raises(mmm.UnreachableError) as info:
        mmm.paths.check_reachable(paper_arm, path)
    e = info.value
    assert e.index == first and first > 0
    assert np.allclose(e.point, path.points[first])
    assert e.missing == pytest.approx(dist[first] - reach, abs=1e-12)
    assert f"sample {first}" in str(e) and "missing" in str(e)
    with pytest.raises(mmm.UnreachableError):
        mmm.plan(paper_arm, path)


def test_reachable_variant_and_dimension_check(paper_arm):
    mmm.paths.check_reachable(paper_arm, mmm.paths.circle((0.8, 0.3), (0.8, 0.05)))
    with pytest.raises(PathError, match="3-D"):
        mmm.paths.check_reachable(paper_arm, mmm.paths.line([0, 0.5, 0], [0.5, 0.5, 0]))


def test_workspace_is_minkowski_sum(paper_arm):
    """Every point inside the workspace has a division point both sub-arms reach."""
    ws = paper_arm.workspace()
    assert ws.r_max == pytest.approx(1.32) and ws.r_min == 0.0
    rng = np.random.default_rng(3)
    for _ in range(50):
        r = rng.uniform(0.01, 1.31)
        ang = rng.uniform(-np.pi, np.pi)
        p = r * np.array([np.cos(ang), np.sin(ang)])
        pM = p * max(0.0, (r - 0.3)) / r  # pull towards the base by up to 0.3 m
        sol = paper_arm.ik(p, pM)
        assert np.linalg.norm(paper_arm.tip(sol.q) - p) < 1e-9
        assert ws.missing(p[None])[0] == 0.0


# ------------------------------------------------------------------ time laws
def _speeds(path):
    """Finite-difference speeds of the samples (N - 1,), m/s."""
    return np.linalg.norm(np.diff(path.points, axis=0), axis=1) / np.diff(path.t)


def _minimum_jerk_paths(law="minimum-jerk"):
    """Paths with the time law ``law``, and their geometric lengths (m)."""
    c, s = (0.6, 0.3), (0.6, 0.05)
    wp = np.array([[0.2, 0.1], [0.7, 0.1], [0.7, 0.6], [0.3, 0.5]])
    return {
        "circle": (
            mmm.paths.circle(c, s, samples=120, duration=4.0, time_law=law),
            2 * np.pi * 0.25,
        ),
        "spatial circle": (
            mmm.paths.circle((0.5, 0, 0.3), (0.5, 0.2, 0.3), samples=90, time_law=law),
            2 * np.pi * 0.2,
        ),
        "line": (
            mmm.paths.line([0.2, 0.3], [0.8, -0.1], samples=80, duration=1.5, time_law=law),
            float(np.hypot(0.6, 0.4)),
        ),
        "waypoints": (
            mmm.paths.waypoints(wp, samples=101, duration=3.0, time_law=law),
            0.5 + 0.5 + float(np.hypot(0.4, 0.1)),
        ),
    }


@pytest.mark.parametrize("name", ["circle", "spatial circle", "line", "waypoints"])
def test_the_default_s_curve_starts_and_ends_at_rest_with_a_lower_peak(name):
    """The default law (s-curve): uniform times, at rest at both ends (speed and acceleration
    ~0), peak speed 4/3 of the mean (against 15/8 for minimum-jerk), cruise in the middle."""
    path, length = _minimum_jerk_paths("s-curve")[name]
    default = {"circle": mmm.paths.circle((0.6, 0.3), (0.6, 0.05), samples=120, duration=4.0)}
    if name in default:
        assert np.array_equal(default[name].points, path.points)
    assert path.time_law == "s-curve" and mmm.paths.AT_REST == ("minimum-jerk", "s-curve")
    v = _speeds(path)
    mean = length / path.duration
    h = 1.0 / (len(path) - 1)
    assert v[0] < 10 * h * mean and v[-1] < 10 * h * mean and v[0] > 0
    assert v.max() == pytest.approx(4 / 3 * mean, rel=2e-3)
    mid = len(v) // 2
    assert np.allclose(v[mid - 5 : mid + 5], 4 / 3 * mean, rtol=2e-3)  # cruising
    acc = np.diff(v) / np.diff(path.t)[1:]
    assert abs(acc[0]) < 0.2 * np.abs(acc).max() and abs(acc[-1]) < 0.2 * np.abs(acc).max()


@pytest.mark.parametrize("name", ["circle", "spatial circle", "line", "waypoints"])
def test_minimum_jerk_paths_start_and_end_at_rest(name):
    path, length = _minimum_jerk_paths()[name]
    assert path.params["time_law"] == "minimum-jerk" and path.time_law == "minimum-jerk"
    assert np.allclose(np.diff(path.t), path.duration / (len(path) - 1))  # uniform times
    v = _speeds(path)
    mean = length / path.duration
    # u(h) = 10 h^3 + O(h^4): the first and last steps are a tiny fraction of the mean speed
    h = 1.0 / (len(path) - 1)
    assert v[0] < 12 * h**2 * mean and v[-1] < 12 * h**2 * mean
    assert v[0] > 0 and v[-1] > 0  # but it does move
    # peak speed 15/8 of the mean, in the middle
    assert v.max() == pytest.approx(15 / 8 * mean, rel=1e-3)
    assert abs(np.argmax(v) - (len(v) - 1) / 2) <= 1
    # accelerations vanish at the ends too: second differences O(h) of the peak
    acc = np.diff(v) / np.diff(path.t)[1:]
    assert abs(acc[0]) < 100 * h * mean / path.duration
    assert abs(acc[-1]) < 100 * h * mean / path.duration
    # the constant law does not stop
    const = path.retimed(path.duration, "constant")
    assert const.time_law == "constant"
    assert _speeds(const)[0] == pytest.approx(mean, rel=1e-3)
    assert _speeds(const)[-1] == pytest.approx(mean, rel=1e-3)


def test_path_fraction_and_its_inverse():
    tau = np.linspace(0, 1, 1001)
    u = mmm.paths.path_fraction(tau, "minimum-jerk")
    assert u[0] == 0 and u[-1] == 1 and np.all(np.diff(u) > 0)
    assert np.allclose(u, 10 * tau**3 - 15 * tau**4 + 6 * tau**5, atol=1e-15)
    e = 1e-4  # zero slope and curvature at both ends
    for a, b in ((0.0, e), (1.0, 1.0 - e)):
        d1 = (
            mmm.paths.path_fraction(b, "minimum-jerk") - mmm.paths.path_fraction(a, "minimum-jerk")
        ) / (b - a)
        assert abs(d1) < 11 * e**2
    assert np.array_equal(mmm.paths.path_fraction(tau, "constant"), tau)
    # the inverse: monotone, round trip, exact ends
    s = np.concatenate([np.linspace(0, 1, 20001), np.geomspace(1e-15, 1e-3, 200)])
    s.sort()
    inv = mmm.paths.path_fraction_inverse(s, "minimum-jerk")
    assert np.all(np.diff(inv) >= 0) and inv[0] == 0.0 and inv[-1] == 1.0
    assert np.allclose(mmm.paths.path_fraction(inv, "minimum-jerk"), s, rtol=0, atol=1e-15)
    assert np.allclose(mmm.paths.path_fraction_inverse(u, "minimum-jerk"), tau, atol=1e-7)


def test_waypoints_keep_their_points_and_get_minimum_jerk_times():
    rng = np.random.default_rng(5)
    wp = np.cumsum(rng.uniform(0.001, 0.2, size=(30, 2)), axis=0)  # uneven spacing
    path = mmm.paths.waypoints(wp, duration=5.0, time_law="minimum-jerk")
    assert np.array_equal(path.points, wp)
    t = path.t
    assert t[0] == 0.0 and t[-1] == 5.0 and np.all(np.diff(t) > 0)  # monotone
    seg = np.linalg.norm(np.diff(wp, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
    # the arc length follows the law at the chosen times
    assert np.allclose(mmm.paths.path_fraction(t / 5.0, "minimum-jerk"), s, rtol=0, atol=1e-14)
    # independently: the time of each point by bisection on the quintic
    for k in (1, 7, 15, 28):
        lo, hi = 0.0, 1.0
        for _ in range(80):
            mid = (lo + hi) / 2
            if 10 * mid**3 - 15 * mid**4 + 6 * mid**5 < s[k]:
                lo = mid
            else:
                hi = mid
        assert t[k] == pytest.approx(5.0 * lo, abs=1e-12)
    # retimed: same points, times scaled
    slow = path.retimed(10.0)
    assert np.array_equal(slow.points, wp) and np.allclose(slow.t, 2 * t, rtol=1e-15)
    # repeated points cannot get distinct times under the law, but can at uniform times
    rep = np.vstack([wp[:3], wp[2:3], wp[3:]])
    with pytest.raises(PathError, match="waypoints 2 and 3"):
        mmm.paths.waypoints(rep)
    assert len(mmm.paths.waypoints(rep, time_law="constant")) == len(rep)
    with pytest.raises(PathError, match="zero-length"):
        mmm.paths.waypoints([[1, 1], [1, 1]])


def test_retimed_keeps_the_geometry():
    c, s = np.array([0.6, 0.3]), np.array([0.6, 0.05])
    path = mmm.paths.circle(c, s, samples=50, duration=4.0, turns=1.5, time_law="minimum-jerk")
    slow = path.retimed(9.0)
    # same law: the same points at the same path parameters, only the times change
    assert np.allclose(slow.points, path.points, atol=1e-15)
    assert np.allclose(slow.t, path.t * 9.0 / 4.0) and slow.duration == pytest.approx(9.0)
    assert slow.params["duration"] == 9.0 and slow.params["turns"] == 1.5
    # another law: the same circle, the angle now uniform in time
    const = path.retimed(2.0, "constant")
    assert const.params["time_law"] == "constant"
    angle = np.unwrap(np.arctan2(*(const.points - c).T[::-1]))
    assert np.allclose(angle - angle[0], np.linspace(0, 3 * np.pi, 50), atol=1e-12)
    assert np.allclose(np.linalg.norm(const.points - c, axis=1), 0.25, atol=1e-15)
    assert np.allclose(const.retimed(4.0, "minimum-jerk").points, path.points, atol=1e-15)
    # spatial circle and line
    n = np.array([0.0, 1.0, 1.0])
    sp = mmm.paths.circle(
        (0.5, 0, 0.3), (0.7, 0, 0.3), samples=40, normal=n, time_law="minimum-jerk"
    )
    assert np.allclose(sp.retimed(1.0).points, sp.points, atol=1e-15)
    ln = mmm.paths.line([0.2, 0.3], [0.8, -0.1], samples=25, time_law="minimum-jerk")
    lc = ln.retimed(3.0, "constant")
    assert np.allclose(
        lc.points, mmm.paths.line([0.2, 0.3], [0.8, -0.1], 25, 3.0, "constant").points
    )
    u = np.linalg.norm(ln.points - ln.points[0], axis=1) / np.linalg.norm([0.6, -0.4])
    assert np.allclose(
        u, mmm.paths.path_fraction(np.linspace(0, 1, 25), "minimum-jerk"), atol=1e-15
    )


def test_retimed_path_of_unknown_kind_follows_its_polyline():
    theta = np.linspace(0, 1.2, 40) ** 2  # an uneven sampling of a curve
    pts = np.column_stack([np.cos(theta), 0.5 * np.sin(theta)])
    custom = mmm.Path(pts, np.linspace(0, 1, 40) ** 1.5, kind="measured", params={"k": 1})
    out = custom.retimed(3.0, "minimum-jerk")
    assert out.kind == "measured" and out.params["k"] == 1 and len(out) == 40
    assert out.params["time_law"] == "minimum-jerk" and out.params["duration"] == 3.0
    assert np.allclose(out.t, np.linspace(0, 3, 40))
    assert np.allclose(out.points[[0, -1]], pts[[0, -1]], atol=1e-15)
    # every new point lies on a segment of the old polyline ...
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s_old = np.concatenate([[0.0], np.cumsum(seg)])
    for p in out.points:
        a, b = pts[:-1], pts[1:]
        w = np.clip(np.einsum("ij,ij->i", p - a, b - a) / seg**2, 0, 1)
        assert np.min(np.linalg.norm(a + w[:, None] * (b - a) - p, axis=1)) < 1e-14
    # ... at the arc length the law gives
    s_new = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(out.points, axis=0), axis=1))])
    # (chords of a polyline are shorter than its arcs only where a sample straddles a corner)
    frac = mmm.paths.path_fraction(np.linspace(0, 1, 40), "minimum-jerk") * s_old[-1]
    assert np.all(s_new <= frac + 1e-12) and np.allclose(s_new, frac, atol=2e-3)
    # the default law of a path without one is "constant"
    assert custom.retimed(2.0).params["time_law"] == "constant"
    with pytest.raises(PathError, match="single-sample"):
        mmm.Path(pts[:1], np.zeros(1)).retimed(1.0)


def test_time_law_survives_to_dict_and_old_paths_default_to_constant():
    path = mmm.paths.circle((0.6, 0.3), (0.6, 0.05), samples=20, time_law="minimum-jerk")
    back = mmm.Path.from_dict(path.to_dict())
    assert back.time_law == "minimum-jerk"
    assert np.allclose(back.retimed(4.0).points, path.points, atol=1e-15)
    # a path saved before time laws: uniform speed, rebuilt as such
    old = mmm.paths.circle((0.6, 0.3), (0.6, 0.05), samples=20, time_law="constant")
    params = {k: v for k, v in old.params.items() if k != "time_law"}
    legacy = mmm.Path(old.points, old.t, "circle", params)
    assert legacy.time_law is None
    assert np.allclose(legacy.retimed(8.0).points, old.points, atol=1e-15)


@pytest.mark.parametrize(
    "call",
    [
        lambda: mmm.paths.circle([0, 0], [1, 0], time_law="cubic"),
        lambda: mmm.paths.line([0, 0], [1, 0], time_law="Minimum-Jerk"),
        lambda: mmm.paths.waypoints([[0, 0], [1, 0]], time_law=None),
        lambda: mmm.paths.waypoints([[0, 0], [1, 0]], samples=5, time_law="trapezoid"),
        lambda: mmm.paths.line([0, 0], [1, 0]).retimed(2.0, "fast"),
        lambda: mmm.paths.path_fraction(0.5, "linear"),
        lambda: mmm.paths.path_fraction_inverse(0.5, "linear"),
    ],
)
def test_unknown_time_law_names_the_valid_ones(call):
    with pytest.raises(PathError) as info:
        call()
    assert "'minimum-jerk'" in str(info.value) and "'constant'" in str(info.value)
    assert "'s-curve'" in str(info.value)
    assert tuple(mmm.paths.TIME_LAWS) == ("minimum-jerk", "s-curve", "constant")


@pytest.mark.parametrize("duration", [0.0, -1.0, np.nan, np.inf])
def test_retimed_bad_duration(duration):
    with pytest.raises(PathError, match="duration"):
        mmm.paths.line([0, 0], [1, 0]).retimed(duration)


def test_random_circles_take_a_time_law(paper_arm):
    (a,) = mmm.paths.random_circles(paper_arm, 1, rng=2)
    (b,) = mmm.paths.random_circles(paper_arm, 1, rng=2, time_law="constant")
    assert a.time_law == "s-curve" and b.time_law == "constant"
    assert np.allclose(a.points[[0, -1]], b.points[[0, -1]])
    assert np.allclose(a.retimed(a.duration, "constant").points, b.points, atol=1e-15)
