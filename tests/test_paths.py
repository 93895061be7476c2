"""Task paths (mmm.paths) and the reachability check."""

from __future__ import annotations

import numpy as np
import pytest

import mmm
from mmm.errors import PathError


def test_circle_geometry():
    c, s = np.array([0.8, 0.3]), np.array([0.8, 0.05])
    path = mmm.paths.circle(center=c, start=s, samples=61, duration=3.0)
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
    line = mmm.paths.line([0.2, 0.3], [0.8, -0.1], samples=7, duration=1.5)
    d = np.diff(line.points, axis=0)
    assert np.allclose(d, d[0]) and np.allclose(line.points[-1], [0.8, -0.1])
    wp = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]])
    path = mmm.paths.waypoints(wp, samples=31)
    seg = np.linalg.norm(np.diff(path.points, axis=0), axis=1)
    assert np.allclose(seg, 3.0 / 30)  # constant speed: total length 3 m
    assert np.allclose(path.points[[0, -1]], wp[[0, -1]])
    raw = mmm.paths.waypoints(wp)
    assert np.array_equal(raw.points, wp) and len(raw.t) == 3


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
