from __future__ import annotations

import numpy as np
import pytest

from argo_common.core.classes import autoware_label, to_av1_class
from argo_common.core.se3 import SE3, quat_wxyz_to_xyzw, quat_xyzw_to_wxyz, wrap_angle


def test_quaternion_orders_round_trip() -> None:
    q_wxyz = np.array([0.9238795, 0.0, 0.0, 0.3826834])  # 45° about z, scalar first
    np.testing.assert_allclose(quat_wxyz_to_xyzw(q_wxyz), [0.0, 0.0, 0.3826834, 0.9238795])
    np.testing.assert_allclose(quat_xyzw_to_wxyz(quat_wxyz_to_xyzw(q_wxyz)), q_wxyz)


def test_av1_pose_json_convention_rotates_points() -> None:
    # AV1 JSON stores (w, x, y, z): 90° about z maps the egovehicle x axis onto the city y axis.
    city_SE3_ego = SE3.from_quat_wxyz(
        np.array([np.sqrt(0.5), 0, 0, np.sqrt(0.5)]), np.array([10.0, 20.0, 1.0])
    )
    out = city_SE3_ego.transform_points(np.array([[1.0, 0.0, 0.0]]))
    np.testing.assert_allclose(out, [[10.0, 21.0, 1.0]], atol=1e-12)
    assert city_SE3_ego.yaw_rad == pytest.approx(np.pi / 2)


def test_inverse_and_compose() -> None:
    a = SE3.from_quat_xyzw(
        np.array([0.1, -0.2, 0.3, 0.9]) / np.linalg.norm([0.1, -0.2, 0.3, 0.9]), np.array([1.0, 2.0, 3.0])
    )
    ident = a.compose(a.inverse())
    np.testing.assert_allclose(ident.matrix, np.eye(4), atol=1e-12)
    pts = np.random.default_rng(0).normal(size=(100, 3))
    np.testing.assert_allclose(a.inverse().transform_points(a.transform_points(pts)), pts, atol=1e-12)


def test_invalid_inputs_name_the_problem() -> None:
    with pytest.raises(ValueError, match="quaternion"):
        SE3.from_quat_wxyz(np.array([np.nan, 0, 0, 1]), np.zeros(3))
    with pytest.raises(ValueError, match="3x3"):
        SE3(rotation=np.eye(2))


def test_wrap_angle() -> None:
    np.testing.assert_allclose(
        wrap_angle(np.array([3 * np.pi, -3 * np.pi / 2, 0.5])), [-np.pi, np.pi / 2, 0.5]
    )


def test_class_mapping() -> None:
    assert to_av1_class("REGULAR_VEHICLE") == "VEHICLE"
    assert to_av1_class("vehicle") == "VEHICLE"
    assert to_av1_class("BOX_TRUCK") == "LARGE_VEHICLE"
    assert autoware_label("PEDESTRIAN") == 7
    assert autoware_label("REGULAR_VEHICLE") == 1
