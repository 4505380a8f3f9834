"""Raster map layers (driveable area, ROI, ground height) indexed by integer array lookups.

Two city→image conventions exist and both are honoured exactly:

* AV2 (``*___img_Sim2_city.json``): ``img = s · (R · city + t)``, then truncated to integers
  (av2-api ``RasterMapLayer.get_raster_values_at_coords``).
* AV1 (``*_npyimage_to_city_se2_*.npy``, a 3×3 SE(2) matrix): despite the name the reference
  loader applies it to *rounded* city coordinates, ``img = R · round(city) + t``.

Lookups are one affine transform, one floor and one gather into a raster padded by a one-cell
border of the fill value, so out-of-range points need no mask.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import cv2
import numpy as np
import numpy.typing as npt
from PIL import Image, ImageDraw

from argo_common.core.typing import NDArrayBool, NDArrayByte, NDArrayFloat

_CV_ROW = 1024


@dataclass(frozen=True)
class PreparedPoints:
    """City x and y cast once to float32 and laid out for OpenCV (rows of 1024: images must stay
    below 32767 rows and columns), so several raster layers can be queried from one cast.
    float32 keeps ~0.5 mm precision at 5 km from the city origin."""

    points: NDArrayFloat  # the original (N,D) float64 points
    x: npt.NDArray[np.float32]  # (ceil(N/1024), 1024)
    y: npt.NDArray[np.float32]
    n: int


def prepare_points(points: NDArrayFloat) -> PreparedPoints:
    n = len(points)
    rows = max(1, -(-n // _CV_ROW))
    x = np.zeros((rows, _CV_ROW), dtype=np.float32)
    y = np.zeros((rows, _CV_ROW), dtype=np.float32)
    x.reshape(-1)[:n] = points[:, 0]
    y.reshape(-1)[:n] = points[:, 1]
    return PreparedPoints(points, x, y, n)


@dataclass(frozen=True)
class Sim2:
    """``img = s · (R · city + t)`` (av2-api convention); R is 2×2, t is (2,)."""

    R: NDArrayFloat
    t: NDArrayFloat
    s: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "R", np.asarray(self.R, dtype=np.float64).reshape(2, 2))
        object.__setattr__(self, "t", np.asarray(self.t, dtype=np.float64).reshape(2))
        if not np.isfinite(self.s) or self.s <= 0:
            raise ValueError(f"Sim2 scale must be positive, got {self.s}")

    @property
    def affine(self) -> NDArrayFloat:
        """The 2×3 matrix A with ``img = A[:, :2] · city + A[:, 2]``."""
        return np.hstack([self.s * self.R, (self.s * self.t)[:, None]])

    def inverse_affine(self) -> NDArrayFloat:
        """The 2×3 matrix taking image (column, row) to city (x, y)."""
        a = self.affine
        lin_inv = np.linalg.inv(a[:, :2])
        return np.hstack([lin_inv, (-lin_inv @ a[:, 2])[:, None]])


@dataclass
class RasterLayer:
    """A 2D raster with its city→image transform.

    ``affine`` (2×3) maps city (x, y) to image (column, row); ``round_city`` rounds city coordinates
    first (AV1); image coordinates are then floored (AV2 truncates; identical inside the raster).
    """

    array: npt.NDArray[np.generic]
    affine: NDArrayFloat
    fill_value: float
    round_city: bool = False
    _padded: npt.NDArray[np.generic] = field(init=False, repr=False)
    _axis_aligned: bool = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.array.ndim != 2:
            raise ValueError(f"raster must be 2D, got shape {self.array.shape}")
        self.affine = np.asarray(self.affine, dtype=np.float64).reshape(2, 3)
        padded = np.full(
            (self.array.shape[0] + 2, self.array.shape[1] + 2), self.fill_value, dtype=self.array.dtype
        )
        padded[1:-1, 1:-1] = self.array
        self._padded = padded
        self._axis_aligned = bool(self.affine[0, 1] == 0.0 and self.affine[1, 0] == 0.0)
        h, w = self.array.shape
        # OpenCV path (cv2.remap): rasters below 32767 cells a side, uint8 or float32.
        self._cv_ok = bool(
            h < 32767
            and w < 32767
            and self.array.dtype in (np.uint8, np.float32)
            and self.array.flags.c_contiguous
        )

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.array.shape[0]), int(self.array.shape[1]))

    def city_to_image(self, points: NDArrayFloat) -> NDArrayFloat:
        """Continuous image coordinates (column, row) of city points (N,2|3)."""
        xy = points[:, :2]
        if self.round_city:
            xy = np.rint(xy)
        if self._axis_aligned:
            return xy * self.affine[:, 0:2].diagonal() + self.affine[:, 2]
        out: NDArrayFloat = xy @ self.affine[:, :2].T + self.affine[:, 2]
        return out

    def image_to_city(self, cols_rows: NDArrayFloat) -> NDArrayFloat:
        """City (x, y) of image coordinates (column, row); the inverse of :meth:`city_to_image`."""
        lin_inv = np.linalg.inv(self.affine[:, :2])
        out: NDArrayFloat = (np.asarray(cols_rows, dtype=np.float64) - self.affine[:, 2]) @ lin_inv.T
        return out

    def flat_indices(self, points: NDArrayFloat) -> npt.NDArray[np.intp]:
        """Indices into the padded raster (border cells hold the fill value)."""
        h, w = self.array.shape
        if self._axis_aligned and not self.round_city:
            sx, sy = self.affine[0, 0], self.affine[1, 1]
            cols = points[:, 0] * sx
            cols += self.affine[0, 2] + 1.0
            rows = points[:, 1] * sy
            rows += self.affine[1, 2] + 1.0
        else:
            img = self.city_to_image(points)
            if self.round_city:
                img = np.rint(img)  # integral up to float error after rounding the city coordinates
            cols = img[:, 0] + 1.0
            rows = img[:, 1] + 1.0
        # NaN → 0 (the border) via clip after nan_to_num; floor is exact for the valid range.
        np.clip(cols, 0.0, w + 1.0, out=cols)
        np.clip(rows, 0.0, h + 1.0, out=rows)
        ci = np.nan_to_num(cols, nan=0.0, copy=False).astype(np.intp)
        ri = np.nan_to_num(rows, nan=0.0, copy=False).astype(np.intp)
        ri *= w + 2
        ri += ci
        return ri

    def values_at(self, points: NDArrayFloat) -> npt.NDArray[np.generic]:
        """Raster value at each city point (N,2|3); ``fill_value`` off the raster or for NaN input.

        Uses OpenCV (``cv2.transform`` + ``cv2.remap`` nearest, two C passes over float32
        coordinates) when the raster allows it, else an exact numpy gather.
        """
        if self._cv_ok and len(points) > 0:
            return self._values_cv(points)
        return np.take(self._padded.reshape(-1), self.flat_indices(points))

    def values_at_numpy(self, points: NDArrayFloat) -> npt.NDArray[np.generic]:
        """The numpy gather path of :meth:`values_at` (float64 throughout)."""
        return np.take(self._padded.reshape(-1), self.flat_indices(points))

    def _values_cv(self, points: NDArrayFloat) -> npt.NDArray[np.generic]:
        return self.values_at_prepared(prepare_points(points))

    def values_at_prepared(self, prep: PreparedPoints) -> npt.NDArray[np.generic]:
        """:meth:`values_at` for points already cast by :func:`prepare_points` (share it across layers)."""
        if not self._cv_ok:
            return self.values_at_numpy(prep.points)
        x, y = prep.x, prep.y
        if self.round_city:
            x, y = np.rint(x), np.rint(y)
            a = self.affine.astype(np.float32)  # integral image coords: remap rounds to nearest
        else:
            a = self.affine.astype(np.float32)
            a[:, 2] -= np.float32(0.5)  # remap rounds to nearest: floor(v) = round(v − ½)
        if self._axis_aligned:
            map_x = x * a[0, 0]
            map_x += a[0, 2]
            map_y = y * a[1, 1]
            map_y += a[1, 2]
        else:
            map_x = x * a[0, 0] + y * a[0, 1] + a[0, 2]
            map_y = x * a[1, 0] + y * a[1, 1] + a[1, 2]
        out = cv2.remap(
            self.array,  # type: ignore[arg-type]
            map_x,
            map_y,
            interpolation=cv2.INTER_NEAREST,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=self.fill_value,
        )
        return out.reshape(-1)[: prep.n]

    def cell_centers_city(self) -> tuple[NDArrayFloat, NDArrayFloat]:
        """City x and y of every cell centre, each (H, W)."""
        h, w = self.array.shape
        cols, rows = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
        xy = self.image_to_city(np.stack([cols.ravel(), rows.ravel()], axis=1))
        return xy[:, 0].reshape(h, w), xy[:, 1].reshape(h, w)


def rasterize_polygons(
    polygons_xy: list[NDArrayFloat], resolution_m: float, pad_m: float = 0.0
) -> tuple[NDArrayByte, NDArrayFloat]:
    """Fill polygons into a uint8 0/1 raster (av2-api ``DrivableAreaMapLayer.from_vector_data``).

    Bounds are the floor/ceil of the vertices (widened by ``pad_m``), the scale is
    ``1 / resolution_m``, vertices are rounded to integer cells and filled with OpenCV.
    Returns the mask and its 2×3 city→image affine.
    """
    if not polygons_xy:
        return np.zeros((1, 1), dtype=np.uint8), np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    counts = np.array([len(p) for p in polygons_xy])
    coords = np.concatenate([p[:, :2] for p in polygons_xy], axis=0)
    return rasterize_rings(coords, np.concatenate([[0], np.cumsum(counts)]), resolution_m, pad_m)


def rasterize_rings(
    coords: NDArrayFloat, offsets: npt.ArrayLike, resolution_m: float, pad_m: float = 0.0
) -> tuple[NDArrayByte, NDArrayFloat]:
    """:func:`rasterize_polygons` for rings stored as ``coords[offsets[i]:offsets[i+1]]``."""
    xy = coords[:, :2]
    x_min = np.floor(xy[:, 0].min() - pad_m)
    y_min = np.floor(xy[:, 1].min() - pad_m)
    x_max = np.ceil(xy[:, 0].max() + pad_m)
    y_max = np.ceil(xy[:, 1].max() + pad_m)
    scale = 1.0 / resolution_m
    img_h = int((y_max - y_min + 1) * scale)
    img_w = int((x_max - x_min + 1) * scale)
    affine = Sim2(R=np.eye(2), t=np.array([-x_min, -y_min]), s=scale).affine
    # s · (city + t) in av2's order of operations: vertices on half cells round the same way
    img = np.round((xy - np.array([x_min, y_min])) * scale).astype(np.int32)
    off = np.asarray(offsets).tolist()
    # Pillow, one polygon at a time, outline included: exactly av2-api's get_mask_from_polygons
    # (OpenCV's fillPoly treats edge pixels differently, and a single fillPoly over many
    # contours fills by edge parity, punching holes where polygons overlap).
    canvas = Image.new("L", size=(img_w, img_h), color=0)
    draw = ImageDraw.Draw(canvas)
    flat = img.reshape(-1).tolist()  # Pillow takes flat [x0, y0, x1, y1, ...] sequences
    for a, b in itertools.pairwise(off):
        if b - a >= 2:
            draw.polygon(flat[2 * a : 2 * b], outline=1, fill=1)
    mask = np.array(canvas, dtype=np.uint8)
    return mask, affine


def dilate_by_l2(mask: NDArrayByte, dilation_cells: float) -> NDArrayByte:
    """Cells within ``dilation_cells`` (L2) of a set cell (av2-api ``dilate_by_l2``)."""
    if dilation_cells < 0:
        raise ValueError(f"dilation must be non-negative, got {dilation_cells}")
    distance = cv2.distanceTransform(
        (1 - mask).astype(np.uint8), distanceType=cv2.DIST_L2, maskSize=cv2.DIST_MASK_PRECISE
    )
    out: NDArrayByte = (distance <= dilation_cells).astype(np.uint8)
    return out


def boolean_at(layer: RasterLayer, points: NDArrayFloat) -> NDArrayBool:
    """``values_at(points) == 1`` for 0/1 layers."""
    out: NDArrayBool = layer.values_at(points) == 1
    return out
