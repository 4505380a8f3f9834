"""The paper's 2D curvilinear centerline frame: (a, o) = (arc length along, signed offset left +).

Each centerline segment i owns the quadrilateral strip between the *miter lines* at its two
vertices: ``p = v_i + t·d_i + o·((1-t)·m_i + t·m_{i+1})`` with ``t ∈ [0, 1]``, where ``m_k`` is the
miter vector at vertex k scaled so that ``m_k · n_i = 1`` for both adjacent segment normals. Then
``o`` is exactly the signed distance to the segment's line, ``a = s_i + t·|d_i|`` is the arc length
of the foot point, and the map is a bijection inside the strip (|o| below the local radius of
curvature), so ``from_curvilinear(to_curvilinear(xy))`` returns ``xy`` to float precision — unlike
the clamped-projection frame, which collapses the wedge outside every bend onto one vertex.
The first and last segments extend the centerline linearly beyond its ends.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from argo_common.core.typing import NDArrayFloat, NDArrayInt

from .errors import InvalidQueryError

# Miter vectors are clipped where a bend is sharper than ~168° (1 / cos(half angle) <= 10).
_MAX_MITER_SCALE = 10.0
_CHUNK_ELEMS = 4_000_000


@dataclass(frozen=True)
class CurvilinearFrame:
    """Precomputed segment geometry of one centerline (reuse it for many queries).

    2D vectors are held as complex numbers (x + iy): with a unit tangent t, the left normal is
    i·t, and ``(p − v)·conj(t)`` gives the along-track component as its real part and the signed
    offset as its imaginary part in one operation.
    """

    vertices_c: npt.NDArray[np.complex128]  # (K,), consecutive duplicates removed
    tangents_c: npt.NDArray[np.complex128]  # (K-1,) unit
    lengths: NDArrayFloat  # (K-1,)
    arc_starts: NDArrayFloat  # (K-1,) arc length at each segment start
    miters_c: npt.NDArray[np.complex128]  # (K,), m_k · n = 1 for both adjacent normals
    _m0t: NDArrayFloat  # m_i · t_i
    _dmt: NDArrayFloat  # (m_{i+1} − m_i) · t_i
    _lo: NDArrayFloat
    _hi: NDArrayFloat

    @classmethod
    def from_centerline(cls, centerline: NDArrayFloat) -> CurvilinearFrame:
        cl = np.asarray(centerline, dtype=np.float64)
        if cl.ndim != 2 or cl.shape[1] < 2:
            raise InvalidQueryError(f"centerline must be (M,2|3), got shape {cl.shape}")
        if len(cl) < 2:
            raise InvalidQueryError(f"centerline needs at least two distinct points, got {len(cl)}")
        v = cl[:, 0] + 1j * cl[:, 1]
        if not np.isfinite(v).all():
            raise InvalidQueryError("centerline holds NaN or inf")
        d = v[1:] - v[:-1]
        lengths = np.abs(d)
        if not (lengths > 1e-9).all():
            v = v[np.concatenate([[True], lengths > 1e-9])]
            if len(v) < 2:
                raise InvalidQueryError("centerline needs at least two distinct points")
            d = v[1:] - v[:-1]
            lengths = np.abs(d)
        t = d / lengths
        n = 1j * t
        arc_starts = np.zeros(len(lengths))
        np.cumsum(lengths[:-1], out=arc_starts[1:])
        miters = np.empty(len(v), dtype=np.complex128)
        miters[0] = n[0]
        miters[-1] = n[-1]
        if len(v) > 2:
            # the vector m with m·n₁ = m·n₂ = 1 for unit normals is (n₁ + n₂) / (1 + n₁·n₂)
            c = 1.0 + (n[:-1] * n[1:].conj()).real
            miters[1:-1] = (n[:-1] + n[1:]) / np.maximum(c, 2.0 / _MAX_MITER_SCALE**2)
        m0t = (miters[:-1] * t.conj()).real
        dmt = ((miters[1:] - miters[:-1]) * t.conj()).real
        lo = np.full(len(lengths), -1e-9)
        hi = np.full(len(lengths), 1.0 + 1e-9)
        lo[0] = -np.inf
        hi[-1] = np.inf
        return cls(v, t, lengths, arc_starts, miters, m0t, dmt, lo, hi)

    @property
    def vertices(self) -> NDArrayFloat:
        """(K,2) vertices (consecutive duplicates removed)."""
        return np.column_stack([self.vertices_c.real, self.vertices_c.imag])

    @property
    def length_m(self) -> float:
        return float(self.arc_starts[-1] + self.lengths[-1])

    def to_curvilinear(self, xy: NDArrayFloat) -> tuple[NDArrayFloat, NDArrayFloat]:
        pts = _as_points(xy)
        pc = pts[:, 0] + 1j * pts[:, 1]
        finite = np.isfinite(pc)
        nseg = len(self.lengths)
        if finite.all() and len(pc) * nseg <= _CHUNK_ELEMS:
            return self._solve(pc)
        a = np.full(len(pc), np.nan)
        o = np.full(len(pc), np.nan)
        step = max(1, _CHUNK_ELEMS // max(nseg, 1))
        idx_all = np.flatnonzero(finite)
        for start in range(0, len(idx_all), step):
            idx = idx_all[start : start + step]
            a[idx], o[idx] = self._solve(pc[idx])
        return a, o

    def _solve(self, p: npt.NDArray[np.complex128]) -> tuple[NDArrayFloat, NDArrayFloat]:
        z = (p[:, None] - self.vertices_c[None, :-1]) * self.tangents_c.conj()  # (N, S)
        along = z.real  # (p − v0)·t
        o = z.imag  # signed distance to each segment's line (left +)
        num = along - o * self._m0t
        den = self.lengths + o * self._dmt
        t = np.divide(num, den, out=np.full_like(num, np.nan), where=den > 0)
        cost = np.where((t >= self._lo) & (t <= self._hi), np.abs(o), np.inf)
        best = np.argmin(cost, axis=1)
        rows = np.arange(len(p))
        tb = t[rows, best]
        ob = o[rows, best]
        none = ~np.isfinite(cost[rows, best])
        if none.any():
            # Outside every strip (|o| beyond the radius of curvature): nearest foot point instead.
            seg = _nearest_segment(p[none], self)
            best[none] = seg
            zn = (p[none] - self.vertices_c[seg]) * self.tangents_c[seg].conj()
            tb[none] = np.clip(zn.real / self.lengths[seg], 0.0, 1.0)
            ob[none] = zn.imag
        a = self.arc_starts[best] + tb * self.lengths[best]
        return a, ob

    def from_curvilinear(self, a: NDArrayFloat, o: NDArrayFloat) -> NDArrayFloat:
        a = np.asarray(a, dtype=np.float64).reshape(-1)
        o = np.asarray(o, dtype=np.float64).reshape(-1)
        if a.shape != o.shape:
            raise InvalidQueryError(f"a and o must have the same length, got {a.shape} and {o.shape}")
        seg: NDArrayInt = np.clip(
            np.searchsorted(self.arc_starts, a, side="right") - 1, 0, len(self.lengths) - 1
        ).astype(np.int64)
        t = (a - self.arc_starts[seg]) / self.lengths[seg]
        m = (1.0 - t) * self.miters_c[seg] + t * self.miters_c[seg + 1]
        z = self.vertices_c[seg] + (t * self.lengths[seg]) * self.tangents_c[seg] + o * m
        return np.column_stack([z.real, z.imag])


def _nearest_segment(p: npt.NDArray[np.complex128], f: CurvilinearFrame) -> NDArrayInt:
    z = (p[:, None] - f.vertices_c[None, :-1]) * f.tangents_c.conj()
    t = np.clip(z.real, 0.0, f.lengths)
    d2 = (z.real - t) ** 2 + z.imag**2
    out: NDArrayInt = np.argmin(d2, axis=1).astype(np.int64)
    return out


def _as_points(xy: NDArrayFloat) -> NDArrayFloat:
    pts = np.asarray(xy, dtype=np.float64)
    if pts.ndim == 1 and pts.shape[0] in (2, 3):
        pts = pts[None, :]
    if pts.ndim != 2 or pts.shape[1] not in (2, 3):
        raise InvalidQueryError(f"points must be (N,2|3), got shape {pts.shape}")
    return pts[:, :2]


def to_curvilinear(xy: NDArrayFloat, centerline: NDArrayFloat) -> tuple[NDArrayFloat, NDArrayFloat]:
    """(N,2) city points → (a (N,), o (N,)) along ``centerline`` (M,2); NaN for NaN input."""
    return CurvilinearFrame.from_centerline(centerline).to_curvilinear(xy)


def from_curvilinear(
    a: NDArrayFloat, o: NDArrayFloat, centerline: NDArrayFloat | None = None
) -> NDArrayFloat:
    """(a, o) along ``centerline`` → (N,2) city points; inverse of :func:`to_curvilinear`.

    Also callable as ``from_curvilinear(ao, centerline)`` with ``ao`` of shape (N,2).
    """
    if centerline is None:
        ao = np.asarray(a, dtype=np.float64).reshape(-1, 2)
        return CurvilinearFrame.from_centerline(o).from_curvilinear(ao[:, 0], ao[:, 1])
    return CurvilinearFrame.from_centerline(centerline).from_curvilinear(a, o)
