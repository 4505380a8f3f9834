"""The curvilinear centerline frame on synthetic centerlines (exact expectations)."""

from __future__ import annotations

import numpy as np
import pytest

from argo_map_server.core import CurvilinearFrame, InvalidQueryError, from_curvilinear, to_curvilinear


def test_straight_line_is_arc_length_and_left_offset() -> None:
    cl = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]])
    a, o = to_curvilinear(np.array([[5.0, 2.0], [15.0, -1.5], [-3.0, 1.0], [25.0, 0.5]]), cl)
    np.testing.assert_allclose(a, [5.0, 15.0, -3.0, 25.0])  # extends linearly past both ends
    np.testing.assert_allclose(o, [2.0, -1.5, 1.0, 0.5])  # left of travel is positive


def test_bend_round_trip_is_exact_including_outside_corner() -> None:
    cl = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])  # a 90° left turn
    # a point in the wedge outside the corner, where a clamped projection is not invertible
    p = np.array([[11.0, -1.0], [12.0, -0.5], [9.0, 3.0], [3.0, -2.0]])
    a, o = to_curvilinear(p, cl)
    np.testing.assert_allclose(from_curvilinear(a, o, cl), p, atol=1e-12)
    # on the miter line of the corner, the arc length is the corner's
    assert a[0] == pytest.approx(10.0)


def test_circle_arc_length_and_offsets() -> None:
    th = np.linspace(0, np.pi / 2, 200)
    r = 30.0
    cl = np.stack([r * np.cos(th), r * np.sin(th)], axis=1)  # counter-clockwise: centre on the left
    f = CurvilinearFrame.from_centerline(cl)
    assert f.length_m == pytest.approx(r * np.pi / 2, rel=1e-4)
    q = np.array([[0.0, 28.0]])  # 2 m inside the circle at the end of the arc: left side
    a, o = f.to_curvilinear(q)
    assert o[0] == pytest.approx(2.0, abs=1e-3)
    assert a[0] == pytest.approx(f.length_m, abs=0.02)  # the last chord is tilted by half a step


def test_random_round_trip_and_nan() -> None:
    rng = np.random.default_rng(0)
    cl = np.cumsum(rng.normal(size=(40, 2)) + np.array([2.0, 0.0]), axis=0)
    a = rng.uniform(0, CurvilinearFrame.from_centerline(cl).length_m, 500)
    o = rng.uniform(-0.3, 0.3, 500)
    xy = from_curvilinear(a, o, cl)
    a2, o2 = to_curvilinear(xy, cl)
    np.testing.assert_allclose(from_curvilinear(a2, o2, cl), xy, atol=1e-9)
    # the form: from_curvilinear(ao, centerline) with ao (N,2)
    np.testing.assert_allclose(from_curvilinear(np.column_stack([a2, o2]), cl), xy, atol=1e-9)
    a3, o3 = to_curvilinear(np.array([[np.nan, 0.0], [1.0, 1.0]]), cl)
    assert np.isnan(a3[0]) and np.isnan(o3[0]) and np.isfinite(a3[1])


def test_bad_centerlines() -> None:
    with pytest.raises(InvalidQueryError, match="two distinct"):
        to_curvilinear(np.zeros((1, 2)), np.array([[1.0, 1.0], [1.0, 1.0]]))
    with pytest.raises(InvalidQueryError, match="two distinct"):
        to_curvilinear(np.zeros((1, 2)), np.array([[1.0, 1.0]]))
    with pytest.raises(InvalidQueryError, match="NaN"):
        to_curvilinear(np.zeros((1, 2)), np.array([[1.0, np.nan], [2.0, 1.0]]))
    with pytest.raises(InvalidQueryError, match="same length"):
        from_curvilinear(np.zeros(2), np.zeros(3), np.array([[0.0, 0.0], [1.0, 0.0]]))
