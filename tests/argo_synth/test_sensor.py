"""The LiDAR model: beam layout, returns on visible faces in the expected number, occlusion, ground."""

from __future__ import annotations

import numpy as np
import pytest
from synth_helpers import slope_height

from argo_common.core.se3 import SE3
from argo_synth.core.ground import GroundModel
from argo_synth.core.raycast import Cuboids, cast_boxes
from argo_synth.core.render import AV1_POINT_DTYPE, render_sweep
from argo_synth.core.sensor import RayBundle, SensorConfig

EXACT = SensorConfig(dropout_base=0.0, dropout_far=0.0, range_noise_std_m=0.0, intensity_noise=0.0)
FLAT = GroundModel.plane(np.array([[-300.0, -300.0], [300.0, 300.0]]), z_m=-0.33)


def test_beam_layout_matches_the_paper() -> None:
    rays = RayBundle.build(SensorConfig())
    el = np.degrees(rays.elevations_rad)
    assert rays.num_rays == 2 * 32 * 1800
    assert el[0].min() == pytest.approx(-25.0) and el[0].max() == pytest.approx(15.0)  # 40° each
    assert el[1].min() == pytest.approx(-15.0) and el[1].max() == pytest.approx(25.0)  # flipped
    lo, hi = max(el[0].min(), el[1].min()), min(el[0].max(), el[1].max())
    assert hi - lo == pytest.approx(30.0)  # overlap
    assert max(el.max(), 0) - el.min() == pytest.approx(50.0)  # total
    assert np.allclose(np.linalg.norm(rays.directions, axis=1), 1.0)
    assert set(np.unique(rays.laser_number)) == set(range(32))


def expected_face_hits(rays: RayBundle, x_face: float, y_half: float, z_lo: float, z_hi: float) -> int:
    """Rays that cross the plane x = x_face within |y| <= y_half and z_lo <= z <= z_hi."""
    o = rays.origins_m[rays.lidar_index]
    d = rays.directions
    fwd = d[:, 0] > 1e-9
    t = np.where(fwd, (x_face - o[:, 0]) / np.where(fwd, d[:, 0], 1.0), 0.0)
    p = o + t[:, None] * d
    return int(np.sum(fwd & (np.abs(p[:, 1]) <= y_half) & (p[:, 2] >= z_lo) & (p[:, 2] <= z_hi)))


def test_box_at_known_range_returns_only_on_its_visible_face_in_the_expected_number() -> None:
    rays = RayBundle.build(EXACT)
    # 2 m deep, 3 m wide, top above both sensors (1.57 m, 1.48 m): only the x = 11 face is visible.
    box = Cuboids.from_yaw(np.array([[12.0, 0.0, 1.0]]), np.array([0.0]), np.array([[2.0, 3.0, 2.0]]))
    res = render_sweep(rays, SE3(), FLAT, box, np.array([50.0]), np.random.default_rng(0))
    on_box = res.hit_box == 0
    p = res.points[on_box]
    assert np.allclose(p["x"], 11.0, atol=1e-4)
    assert np.all(np.abs(p["y"]) <= 1.5 + 1e-4) and np.all((p["z"] >= -1e-4) & (p["z"] <= 2.0 + 1e-4))
    expected = expected_face_hits(rays, 11.0, 1.5, 0.0, 2.0)
    assert res.box_counts[0] == on_box.sum() == expected
    # Independently: beams whose straight-ahead ray meets the face within 0..2 m height, times the
    # 0.2° azimuth columns spanning its 3 m width (2·atan(1.5 / 9.65) / 0.2° ≈ 88 per LiDAR).
    approx = 0
    for lidar in range(2):
        dx = 11.0 - rays.origins_m[lidar, 0]
        z = rays.origins_m[lidar, 2] + dx * np.tan(rays.elevations_rad[lidar])
        beams = int(np.sum((z >= 0.0) & (z <= 2.0)))
        approx += beams * 2.0 * np.degrees(np.arctan(1.5 / dx)) / 0.2
    assert expected == pytest.approx(approx, rel=0.04)


def test_box_seen_from_above_shows_top_and_front_only() -> None:
    rays = RayBundle.build(EXACT)
    box = Cuboids.from_yaw(np.array([[10.0, 0.0, 0.4]]), np.array([0.0]), np.array([[2.0, 2.0, 0.8]]))
    res = render_sweep(rays, SE3(), FLAT, box, np.array([50.0]), np.random.default_rng(0))
    p = res.points[res.hit_box == 0]
    top = np.abs(p["z"] - 0.8) < 1e-4
    front = np.abs(p["x"] - 9.0) < 1e-4
    assert top.sum() > 0 and front.sum() > 0
    assert np.all(top | front)  # never the back (x = 11) or the sides (|y| = 1) of a box dead ahead


def test_box_behind_another_is_occluded() -> None:
    rays = RayBundle.build(EXACT)
    front = ([10.0, 0.0, 1.0], [1.0, 4.0, 4.0])
    back = ([25.0, 0.0, 1.0], [1.0, 2.0, 2.0])  # subtends less than the front box: fully hidden
    both = Cuboids.from_yaw(np.array([front[0], back[0]]), np.zeros(2), np.array([front[1], back[1]]))
    res = render_sweep(rays, SE3(), FLAT, both, np.array([50.0, 50.0]), np.random.default_rng(0))
    assert res.box_counts[0] > 0 and res.box_counts[1] == 0
    alone = render_sweep(
        rays, SE3(), FLAT, both.subset(np.array([1])), np.array([50.0]), np.random.default_rng(0)
    )
    assert alone.box_counts[0] > 100


@pytest.mark.parametrize("tilted", [False, True], ids=["yaw-only", "roll-pitch"])
def test_nearest_box_wins_for_every_ray(tilted: bool) -> None:
    rays = RayBundle.build(EXACT)
    rng = np.random.default_rng(3)
    n = 40
    centers = np.c_[rng.uniform(-40, 40, (n, 2)), rng.uniform(0.5, 2.0, n)]
    centers = centers[np.linalg.norm(centers[:, :2], axis=1) > 5.0]
    boxes = Cuboids.from_yaw(
        centers, rng.uniform(-np.pi, np.pi, len(centers)), rng.uniform(0.5, 4.0, (len(centers), 3))
    )
    if tilted:  # the egovehicle on a slope sees every box rolled and pitched
        from scipy.spatial.transform import Rotation

        tilt = Rotation.from_euler("xy", [0.06, -0.04]).as_matrix()
        boxes = boxes.transformed(tilt, np.zeros(3))
        assert not np.allclose(boxes.rotations[:, 2, 2], 1.0)
    hits = cast_boxes(rays, boxes, 1.0, 200.0, block_pairs=997)  # small blocks: many cross-block cases
    # Brute force on a subset of rays: every box, nearest entry.
    sel = rng.choice(rays.num_rays, 3000, replace=False)
    o = rays.origins_m[rays.lidar_index[sel]]
    d = rays.directions[sel]
    rt = np.transpose(boxes.rotations, (0, 2, 1))
    ol = np.einsum("nij,pnj->pni", rt, o[:, None, :] - boxes.centers_m[None])
    dl = np.einsum("nij,pj->pni", rt, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-0.5 * boxes.sizes_m[None] - ol) / dl
        t2 = (0.5 * boxes.sizes_m[None] - ol) / dl
    tn = np.nanmax(np.minimum(t1, t2), axis=2)
    tf = np.nanmin(np.maximum(t1, t2), axis=2)
    ok = (tn <= tf) & (tn >= 1.0) & (tn <= 200.0)
    t_best = np.where(ok, tn, np.inf).min(axis=1)
    assert np.allclose(
        np.where(np.isfinite(t_best), t_best, -1),
        np.where(np.isfinite(hits.range_m[sel]), hits.range_m[sel], -1),
        atol=1e-3,
    )
    assert np.isfinite(t_best).sum() > 100


def test_ground_returns_lie_on_the_raster_height_within_the_noise() -> None:
    cfg = SensorConfig(range_noise_std_m=0.02)
    rays = RayBundle.build(cfg)
    bounds = np.array([[-250.0, -250.0], [250.0, 250.0]])
    ground = GroundModel.from_map(slope_height, bounds, resolution_m=0.5)
    pose = SE3(translation=np.array([3.0, -2.0, slope_height(np.array([[3.0, -2.0]]))[0] + 0.33]))
    res = render_sweep(rays, pose, ground, Cuboids.empty(), np.zeros(0), np.random.default_rng(1))
    assert res.points.dtype == AV1_POINT_DTYPE
    xyz = np.stack([res.points[k] for k in "xyz"], axis=1).astype(np.float64)
    city = pose.transform_points(xyz)
    dz = city[:, 2] - slope_height(city[:, :2])
    assert 40_000 < res.num_points < 80_000  # open flat land: the downward beams only
    # Range noise along the ray projects onto z by sin(elevation) ≤ sin 25°; bilinear sampling adds ≤ 1 cm.
    assert np.percentile(np.abs(dz), 99.9) < 0.03
    assert np.abs(np.median(dz)) < 0.005
    r = np.linalg.norm(xyz[:, :2], axis=1)
    assert r.max() <= 200.0 and r.min() > 2.0


def test_same_seed_same_points_and_different_seed_different() -> None:
    rays = RayBundle.build(SensorConfig())
    box = Cuboids.from_yaw(np.array([[12.0, 3.0, 0.8]]), np.array([0.3]), np.array([[4.5, 1.9, 1.6]]))
    run = [
        render_sweep(rays, SE3(), FLAT, box, np.array([40.0]), np.random.default_rng(s)).points
        for s in (7, 7, 8)
    ]
    assert run[0].tobytes() == run[1].tobytes()
    assert run[0].tobytes() != run[2].tobytes()


def test_dropout_and_intensity_are_plausible() -> None:
    rays = RayBundle.build(SensorConfig())
    res = render_sweep(rays, SE3(), FLAT, Cuboids.empty(), np.zeros(0), np.random.default_rng(0))
    ideal = render_sweep(
        RayBundle.build(EXACT), SE3(), FLAT, Cuboids.empty(), np.zeros(0), np.random.default_rng(0)
    )
    lost = 1.0 - res.num_points / ideal.num_points
    assert 0.02 < lost < 0.2
    assert 5 <= np.median(res.points["intensity"]) <= 20  # asphalt, like real AV1 sweeps (median 12)
