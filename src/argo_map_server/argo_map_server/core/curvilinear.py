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
        lengths = np.sqrt(np.einsum("ij,ij->i", d, d))
        if not (lengths > 1e-9).all():
            keep = np.concatenate([[True], lengths > 1e-9])
            cl = cl[keep]
            if len(cl) < 2:
                raise InvalidQueryError("centerline needs at least two distinct points")
            d = cl[1:] - cl[:-1]
            lengths = np.sqrt(np.einsum("ij,ij->i", d, d))
        tangents = d / lengths[:, None]
        normals = np.stack([-tangents[:, 1], tangents[:, 0]], axis=1)
        arc_starts = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
        miters = np.empty((len(cl), 2))
        miters[0] = normals[0]
        miters[-1] = normals[-1]
        if len(cl) > 2:
            bis = normals[:-1] + normals[1:]
            norm_bis = np.sqrt(np.einsum("ij,ij->i", bis, bis))
            ok = norm_bis > 1e-9
            bis_unit = np.where(ok[:, None], bis / np.where(ok, norm_bis, 1.0)[:, None], normals[1:])
            cos_half = np.einsum("ij,ij->i", bis_unit, normals[1:])
            scale = 1.0 / np.maximum(cos_half, 1.0 / _MAX_MITER_SCALE)
            miters[1:-1] = bis_unit * scale[:, None]
        return cls(cl, tangents, normals, lengths, arc_starts, miters)

    @property
    def length_m(self) -> float:
        return float(self.arc_starts[-1] + self.lengths[-1])

    def to_curvilinear(self, xy: NDArrayFloat) -> tuple[NDArrayFloat, NDArrayFloat]:
        pts = _as_points(xy)
        n = len(pts)
        a = np.full(n, np.nan)
        o = np.full(n, np.nan)
        finite = np.isfinite(pts).all(axis=1)
        if not finite.any():
            return a, o
        nseg = len(self.lengths)
        step = max(1, _CHUNK_ELEMS // max(nseg, 1))
        idx_all = np.flatnonzero(finite)
        for start in range(0, len(idx_all), step):
            idx = idx_all[start : start + step]
            a[idx], o[idx] = self._solve(pts[idx])
        return a, o

    def _solve(self, p: NDArrayFloat) -> tuple[NDArrayFloat, NDArrayFloat]:
        v0 = self.vertices[:-1]  # (S,2)
        rel = p[:, None, :] - v0[None, :, :]  # (N,S,2)
        o = np.einsum("nsk,sk->ns", rel, self.normals)  # signed distance to each segment's line
        m0 = self.miters[:-1]
        m1 = self.miters[1:]
        num = np.einsum("nsk,sk->ns", rel, self.tangents) - o * np.einsum("sk,sk->s", m0, self.tangents)
        den = self.lengths[None, :] + o * np.einsum("sk,sk->s", m1 - m0, self.tangents)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = num / den
        nseg = len(self.lengths)
        lo = np.zeros(nseg)
        hi = np.ones(nseg)
        lo[0] = -np.inf
        hi[-1] = np.inf
        inside = (t >= lo - 1e-9) & (t <= hi + 1e-9) & (den > 0)
        cost = np.where(inside, np.abs(o), np.inf)
        best = np.argmin(cost, axis=1)
        rows = np.arange(len(p))
        none = ~np.isfinite(cost[rows, best])
        if none.any():
            # Outside every strip (|o| beyond the radius of curvature): nearest foot point instead.
            best[none] = _nearest_segment(p[none], self)
        tb = t[rows, best]
        ob = o[rows, best]
        if none.any():
            rel_n = p[none] - v0[best[none]]
            tb[none] = np.clip(
                np.einsum("nk,nk->n", rel_n, self.tangents[best[none]]) / self.lengths[best[none]], 0, 1
            )
            ob[none] = np.einsum("nk,nk->n", rel_n, self.normals[best[none]])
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


def from_curvilinear(a: NDArrayFloat, o: NDArrayFloat, centerline: NDArrayFloat) -> NDArrayFloat:
    """(a, o) along ``centerline`` → (N,2) city points; inverse of :func:`to_curvilinear`."""
    return CurvilinearFrame.from_centerline(centerline).from_curvilinear(a, o)
