"""Bird's-eye-view renders of the local map (the paper's ``render_local_map_bev_cv2`` / ``_mpl``).

Images are north up: columns grow with city x, rows grow with decreasing city y, the centre of the
image is the query centre. Layers: driveable area (raster), lane polygons, centerlines coloured
by attribute (intersection / left turn / right turn / other) with a dot at each lane's end to show
the direction of travel.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from argo_common.core.typing import NDArrayByte, NDArrayFloat

from .city_map import CityMap
from .errors import InvalidQueryError

#: RGB colours of the render (also used for the MarkerArray of the node).
COLOR_BACKGROUND = (255, 255, 255)
COLOR_DRIVEABLE = (222, 222, 222)
COLOR_LANE_POLYGON = (196, 205, 222)
COLOR_CENTERLINE = (70, 90, 160)
COLOR_INTERSECTION = (230, 130, 30)
COLOR_LEFT_TURN = (40, 160, 60)
COLOR_RIGHT_TURN = (190, 40, 160)

MAX_RENDER_PIXELS = 4096


@dataclass(frozen=True)
class BevGrid:
    """The pixel grid of a render: ``col = (x − x_min) / res``, ``row = (y_max − y) / res``."""

    x_min: float
    y_max: float
    resolution_m: float
    width: int
    height: int

    @classmethod
    def around(cls, center_xy: NDArrayFloat, size_m: float, resolution_m: float) -> BevGrid:
        c = np.asarray(center_xy, dtype=np.float64).reshape(-1)[:2]
        if not np.isfinite(c).all():
            raise InvalidQueryError(f"render centre must be finite, got {c.tolist()}")
        if not (np.isfinite(size_m) and size_m > 0 and np.isfinite(resolution_m) and resolution_m > 0):
            raise InvalidQueryError(f"size_m and resolution_m must be positive, got {size_m}, {resolution_m}")
        n = round(float(size_m) / float(resolution_m))
        if n > MAX_RENDER_PIXELS:
            raise InvalidQueryError(
                f"render of {n}x{n} pixels exceeds {MAX_RENDER_PIXELS}: raise resolution_m or lower size_m"
            )
        n = max(n, 1)
        half = 0.5 * n * resolution_m
        return cls(float(c[0] - half), float(c[1] + half), float(resolution_m), n, n)

    def to_pixels(self, xy: NDArrayFloat) -> NDArrayFloat:
        out: NDArrayFloat = np.column_stack(
            [(xy[:, 0] - self.x_min) / self.resolution_m, (self.y_max - xy[:, 1]) / self.resolution_m]
        )
        return out

    def pixel_centers_city(self) -> NDArrayFloat:
        cols, rows = np.meshgrid(np.arange(self.width) + 0.5, np.arange(self.height) + 0.5)
        out: NDArrayFloat = np.column_stack(
            [self.x_min + cols.ravel() * self.resolution_m, self.y_max - rows.ravel() * self.resolution_m]
        )
        return out

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """x_min, y_min, x_max, y_max."""
        return (
            self.x_min,
            self.y_max - self.height * self.resolution_m,
            self.x_min + self.width * self.resolution_m,
            self.y_max,
        )


def lane_color(city_map: CityMap, lane_id: int) -> tuple[int, int, int]:
    ls = city_map.lane_segments[lane_id]
    if ls.turn_direction == "LEFT":
        return COLOR_LEFT_TURN
    if ls.turn_direction == "RIGHT":
        return COLOR_RIGHT_TURN
    if ls.is_intersection:
        return COLOR_INTERSECTION
    return COLOR_CENTERLINE


def _lanes_in(city_map: CityMap, grid: BevGrid) -> list[int]:
    x0, y0, x1, y1 = grid.bounds
    half = 0.5 * (x1 - x0)
    return city_map.get_lane_ids_in_xy_bbox(0.5 * (x0 + x1), 0.5 * (y0 + y1), half)


def driveable_mask(city_map: CityMap, grid: BevGrid) -> NDArrayByte:
    """(H, W) 0/1 driveable area sampled at the pixel centres (zeros without a raster)."""
    layer = city_map.driveable_layer()
    if layer is None:
        return np.zeros((grid.height, grid.width), dtype=np.uint8)
    vals = layer.values_at(grid.pixel_centers_city())
    out: NDArrayByte = (vals == 1).astype(np.uint8).reshape(grid.height, grid.width)
    return out


_SHIFT = 3  # sub-pixel precision of the OpenCV drawing calls (1/8 pixel)


def render_local_map_bev_cv2(
    city_map: CityMap,
    center_xy: NDArrayFloat,
    size_m: float = 100.0,
    resolution_m: float = 0.2,
    *,
    draw_driveable: bool = True,
    draw_polygons: bool = True,
    line_width_px: int = 2,
) -> NDArrayByte:
    """An RGB (H, W, 3) uint8 render of the map around ``center_xy`` (north up)."""
    grid = BevGrid.around(center_xy, size_m, resolution_m)
    img = np.empty((grid.height, grid.width, 3), dtype=np.uint8)
    img[:] = COLOR_BACKGROUND
    if draw_driveable:
        img[driveable_mask(city_map, grid) == 1] = COLOR_DRIVEABLE
    lanes = _lanes_in(city_map, grid)
    scale = float(1 << _SHIFT)
    if draw_polygons:
        for lid in lanes:
            poly = grid.to_pixels(city_map.lane_segments[lid].polygon[:, :2])
            pts = np.round(poly * scale).astype(np.int32).reshape(-1, 1, 2)
            cv2.fillPoly(img, [pts], COLOR_LANE_POLYGON, lineType=cv2.LINE_AA, shift=_SHIFT)
    for lid in lanes:
        cl = grid.to_pixels(city_map.lane_segments[lid].centerline[:, :2])
        pts = np.round(cl * scale).astype(np.int32).reshape(-1, 1, 2)
        color = lane_color(city_map, lid)
        cv2.polylines(img, [pts], False, color, thickness=line_width_px, lineType=cv2.LINE_AA, shift=_SHIFT)
        end = tuple(int(v) for v in pts[-1, 0])
        cv2.circle(img, end, int((line_width_px + 1) * scale), color, -1, lineType=cv2.LINE_AA, shift=_SHIFT)
    return img


def render_local_map_bev_mpl(
    city_map: CityMap,
    center_xy: NDArrayFloat,
    size_m: float = 100.0,
    ax: Any = None,
    *,
    draw_driveable: bool = True,
    resolution_m: float = 0.5,
) -> Any:
    """Draw the local map on a matplotlib Axes in city coordinates (created when ``ax`` is None).

    Returns the Axes. Matplotlib is imported here, with the non-interactive Agg backend when no
    backend was chosen yet.
    """
    import matplotlib

    if ax is None:
        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(6, 6))
    from matplotlib.collections import LineCollection, PolyCollection

    grid = BevGrid.around(center_xy, size_m, resolution_m)
    x0, y0, x1, y1 = grid.bounds
    if draw_driveable:
        mask = driveable_mask(city_map, grid)
        rgba = np.zeros((grid.height, grid.width, 4))
        rgba[..., :3] = np.array(COLOR_DRIVEABLE) / 255.0
        rgba[..., 3] = mask
        ax.imshow(rgba, extent=(x0, x1, y0, y1), origin="upper", zorder=0)
    lanes = _lanes_in(city_map, grid)
    polys = [city_map.lane_segments[lid].polygon[:, :2] for lid in lanes]
    ax.add_collection(
        PolyCollection(polys, facecolors=np.array(COLOR_LANE_POLYGON) / 255.0, edgecolors="none", zorder=1)
    )
    lines = [city_map.lane_segments[lid].centerline[:, :2] for lid in lanes]
    colors = [np.array(lane_color(city_map, lid)) / 255.0 for lid in lanes]
    ax.add_collection(LineCollection(lines, colors=colors, linewidths=1.2, zorder=2))
    if lines:
        ends = np.array([ln[-1] for ln in lines])
        ax.scatter(ends[:, 0], ends[:, 1], s=6, c=colors, zorder=3)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("city x [m]")
    ax.set_ylabel("city y [m]")
    return ax
