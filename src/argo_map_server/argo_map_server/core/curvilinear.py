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

from argo_common.core.typing import NDArrayFloat, NDArrayInt

from .errors import InvalidQueryError

# Miter vectors are clipped where a bend is sharper than ~168° (1 / cos(half angle) <= 10).
_MAX_MITER_SCALE = 10.0
_CHUNK_ELEMS = 4_000_000


@dataclass(frozen=True)
class CurvilinearFrame:
    """Precomputed segment geometry of one centerline (reuse it for many queries)."""

    vertices: NDArrayFloat  # (K,2), consecutive duplicates removed
    tangents: NDArrayFloat  # (K-1,2) unit
    normals: NDArrayFloat  # (K-1,2) unit, left of the tangent
    lengths: NDArrayFloat  # (K-1,)
    arc_starts: NDArrayFloat  # (K-1,) arc length at each segment start
    miters: NDArrayFloat  # (K,2), m_k · n = 1 for adjacent normals
    # per-segment constants of the solve: p·T − v0·T, p·N − v0·N, miter terms, strip bounds
    _basis: NDArrayFloat  # (2, 2(K-1)): [tangents | normals]ᵀ as columns
    _offset: NDArrayFloat  # (2(K-1),): v0·t and v0·n
    _m0t: NDArrayFloat
    _dmt: NDArrayFloat
    _lo: NDArrayFloat
    _hi: NDArrayFloat

    @classmethod
    def from_centerline(cls, centerline: NDArrayFloat) -> CurvilinearFrame:
        cl = np.asarray(centerline, dtype=np.float64)
        if cl.ndim != 2 or cl.shape[1] < 2:
            raise InvalidQueryError(f"centerline must be (M,2|3), got shape {cl.shape}")
        cl = cl[:, :2]
        if not np.isfinite(cl).all():
            raise InvalidQueryError("centerline holds NaN or inf")
        if len(cl) < 2:
            raise InvalidQueryError(f"centerline needs at least two distinct points, got {len(cl)}")
        d = cl[1:] - cl[:-1]
        lengths = np.sqrt(_rowdot(d, d))
        if not (lengths > 1e-9).all():
            keep = np.concatenate([[True], lengths > 1e-9])
            cl = cl[keep]
            if len(cl) < 2:
                raise InvalidQueryError("centerline needs at least two distinct points")
            d = cl[1:] - cl[:-1]
            lengths = np.sqrt(_rowdot(d, d))
        tangents = d / lengths[:, None]
        normals = np.column_stack([-tangents[:, 1], tangents[:, 0]])
        arc_starts = np.zeros(len(lengths))
        np.cumsum(lengths[:-1], out=arc_starts[1:])
        miters = np.empty((len(cl), 2))
        miters[0] = normals[0]
        miters[-1] = normals[-1]
        if len(cl) > 2:
            # the vector m with m·n₁ = m·n₂ = 1 for unit normals is (n₁ + n₂) / (1 + n₁·n₂)
            n1, n2 = normals[:-1], normals[1:]
            c = 1.0 + _rowdot(n1, n2)
            miters[1:-1] = (n1 + n2) / np.maximum(c, 2.0 / _MAX_MITER_SCALE**2)[:, None]
        v0 = cl[:-1]
        basis = np.concatenate([tangents, normals], axis=0).T
        offset = np.concatenate([_rowdot(v0, tangents), _rowdot(v0, normals)])
        m0t = _rowdot(miters[:-1], tangents)
        dmt = _rowdot(miters[1:] - miters[:-1], tangents)
        nseg = len(lengths)
        lo = np.full(nseg, -1e-9)
        hi = np.full(nseg, 1.0 + 1e-9)
        lo[0] = -np.inf
        hi[-1] = np.inf
        return cls(cl, tangents, normals, lengths, arc_starts, miters, basis, offset, m0t, dmt, lo, hi)

    @property
    def length_m(self) -> float:
        return float(self.arc_starts[-1] + self.lengths[-1])

    def to_curvilinear(self, xy: NDArrayFloat) -> tuple[NDArrayFloat, NDArrayFloat]:
        pts = _as_points(xy)
        finite = np.isfinite(pts).all(axis=1)
        nseg = len(self.lengths)
        if finite.all() and len(pts) * nseg <= _CHUNK_ELEMS:
            return self._solve(pts)
        n = len(pts)
        a = np.full(n, np.nan)
        o = np.full(n, np.nan)
        step = max(1, _CHUNK_ELEMS // max(nseg, 1))
        idx_all = np.flatnonzero(finite)
        for start in range(0, len(idx_all), step):
            idx = idx_all[start : start + step]
            a[idx], o[idx] = self._solve(pts[idx])
        return a, o

    def _solve(self, p: NDArrayFloat) -> tuple[NDArrayFloat, NDArrayFloat]:
        nseg = len(self.lengths)
        proj = p @ self._basis  # (N, 2S): p·t_s, then p·n_s
        proj -= self._offset
        along = proj[:, :nseg]  # (p − v0)·t
        o = proj[:, nseg:]  # signed distance to each segment's line
        num = along - o * self._m0t
        den = self.lengths + o * self._dmt
        t = np.divide(num, den, out=np.full_like(num, np.nan), where=den > 0)
        inside = (t >= self._lo) & (t <= self._hi)
        cost = np.where(inside, np.abs(o), np.inf)
        best = np.argmin(cost, axis=1)
        rows = np.arange(len(p))
        tb = t[rows, best]
        ob = o[rows, best]
        none = ~np.isfinite(cost[rows, best])
        if none.any():
            # Outside every strip (|o| beyond the radius of curvature): nearest foot point instead.
            seg = _nearest_segment(p[none], self)
            best[none] = seg
            rel_n = p[none] - self.vertices[seg]
            tb[none] = np.clip(np.einsum("nk,nk->n", rel_n, self.tangents[seg]) / self.lengths[seg], 0, 1)
            ob[none] = np.einsum("nk,nk->n", rel_n, self.normals[seg])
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
        m = (1.0 - t)[:, None] * self.miters[seg] + t[:, None] * self.miters[seg + 1]
        out: NDArrayFloat = self.vertices[seg] + (t * self.lengths[seg])[:, None] * self.tangents[seg]
        out = out + o[:, None] * m
        return out


def _rowdot(a: NDArrayFloat, b: NDArrayFloat) -> NDArrayFloat:
    """Row-wise dot product of two (N,2) arrays (cheaper than einsum for short arrays)."""
    out: NDArrayFloat = a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]
    return out


def _nearest_segment(p: NDArrayFloat, f: CurvilinearFrame) -> NDArrayInt:
    rel = p[:, None, :] - f.vertices[None, :-1, :]
    t = np.clip(np.einsum("nsk,sk->ns", rel, f.tangents) / f.lengths[None, :], 0.0, 1.0)
    foot = f.vertices[None, :-1, :] + (t * f.lengths[None, :])[..., None] * f.tangents[None]
    d2 = ((p[:, None, :] - foot) ** 2).sum(axis=2)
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
