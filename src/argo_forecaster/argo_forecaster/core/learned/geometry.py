"""Small vectorised geometry for the learned methods: frames and arc-length polylines.

Two normalisations are used:

* the paper's (Chang et al. 2019, Sec. 5.2): translate so the trajectory starts at the origin,
  rotate so the last observed point lies on +x (``paper_frame``);
* an agent-centric one for ``best``: the last observed point at the origin, the current
  heading on +x (``agent_frame``).

Polylines are handled in arc length: ``to_frenet`` gives (a, o) = (arc length of the nearest
point, signed offset, left +) like the map server's curvilinear transform, extrapolating
linearly beyond both ends so that positions before the start or past the end keep a smooth,
invertible coordinate; ``from_frenet`` inverts it.
"""

from __future__ import annotations

import numpy as np

from argo_common.core.typing import NDArrayFloat, NDArrayInt


def rotation_matrices(angle_rad: NDArrayFloat) -> NDArrayFloat:
    """(..., 2, 2) rotations by ``angle_rad`` (counter-clockwise)."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def paper_frame(obs_xy: NDArrayFloat) -> tuple[NDArrayFloat, NDArrayFloat]:
    """(origin (N, 2), angle (N,)) of the paper's normalisation for trajectories (N, T, 2).

    ``normalised = R(-angle) @ (xy - origin)``: first point at the origin, last on +x.
    """
    origin = obs_xy[:, 0, :]
    d = obs_xy[:, -1, :] - origin
    return origin, np.arctan2(d[:, 1], d[:, 0])


def heading_from_history(obs_xy: NDArrayFloat, min_disp_m: float = 0.5) -> NDArrayFloat:
    """(N,) heading of the last observed motion of each (N, T, 2) history.

    Uses the displacement from the most recent point at least ``min_disp_m`` behind the last
    one (robust to jitter of near-stationary tracks); falls back to the whole history.
    """
    last = obs_xy[:, -1:, :]
    dist = np.linalg.norm(obs_xy - last, axis=-1)  # (N, T)
    far = dist >= min_disp_m
    t = obs_xy.shape[1]
    # index of the latest point that is far enough; -1 when none
    idx = np.where(far.any(axis=1), t - 1 - np.argmax(far[:, ::-1], axis=1), 0)
    ref = obs_xy[np.arange(obs_xy.shape[0]), idx]
    d = obs_xy[:, -1, :] - ref
    return np.arctan2(d[:, 1], d[:, 0])


def to_frame(xy: NDArrayFloat, origin: NDArrayFloat, angle: NDArrayFloat) -> NDArrayFloat:
    """Points (N, ..., 2) into the frames (origin (N, 2), angle (N,)): R(-angle)(xy - origin)."""
    shape = xy.shape
    flat = xy.reshape(shape[0], -1, 2)
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    dx, dy = flat[..., 0] - origin[:, None, 0], flat[..., 1] - origin[:, None, 1]
    return np.stack([c * dx + s * dy, c * dy - s * dx], axis=-1).reshape(shape)


def from_frame(xy: NDArrayFloat, origin: NDArrayFloat, angle: NDArrayFloat) -> NDArrayFloat:
    """Inverse of :func:`to_frame`."""
    shape = xy.shape
    flat = xy.reshape(shape[0], -1, 2)
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    x, y = flat[..., 0], flat[..., 1]
    return np.stack([c * x - s * y + origin[:, None, 0], s * x + c * y + origin[:, None, 1]], -1).reshape(
        shape
    )


def arc_lengths(pts: NDArrayFloat) -> NDArrayFloat:
    """(M,) cumulative arc length of a (M, 2) polyline."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])


def to_frenet(
    xy: NDArrayFloat, pts: NDArrayFloat, cum: NDArrayFloat | None = None
) -> tuple[NDArrayFloat, NDArrayFloat]:
    """(a, o) of points (N, 2) w.r.t. the polyline (M >= 2, 2): arc length and signed offset.

    The nearest point over all segments, with the first and last segments extended to infinity
    (so a < 0 before the start, a > length past the end). Offset is positive on the left.
    """
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    p0, p1 = pts[:-1], pts[1:]
    seg = p1 - p0  # (S, 2)
    seg_len = np.linalg.norm(seg, axis=1)
    seg_len = np.where(seg_len > 0, seg_len, 1e-9)
    u = seg / seg_len[:, None]
    rel = xy[:, None, :] - p0[None, :, :]  # (N, S, 2)
    t = np.einsum("nsk,sk->ns", rel, u)
    lo = np.zeros_like(seg_len)
    hi = seg_len.copy()
    lo[0] = -np.inf
    hi[-1] = np.inf
    tc = np.clip(t, lo[None, :], hi[None, :])
    foot = p0[None, :, :] + tc[..., None] * u[None, :, :]
    d2 = np.sum((xy[:, None, :] - foot) ** 2, axis=-1)
    j = np.argmin(d2, axis=1)
    rows = np.arange(xy.shape[0])
    if cum is None:
        cum = arc_lengths(pts)
    a = cum[j] + tc[rows, j]
    r = rel[rows, j]
    cross = u[j, 0] * r[:, 1] - u[j, 1] * r[:, 0]
    o = np.sign(cross) * np.sqrt(d2[rows, j])
    return a, o


def from_frenet(a: NDArrayFloat, o: NDArrayFloat, pts: NDArrayFloat) -> NDArrayFloat:
    """Points (N, 2) at arc length ``a`` and left offset ``o`` of the polyline (extrapolated)."""
    a = np.asarray(a, dtype=np.float64).reshape(-1)
    o = np.asarray(o, dtype=np.float64).reshape(-1)
    pos, tangent = point_and_tangent_at(a, pts)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    return pos + o[:, None] * normal


def point_and_tangent_at(
    a: NDArrayFloat, pts: NDArrayFloat, cum: NDArrayFloat | None = None
) -> tuple[NDArrayFloat, NDArrayFloat]:
    """Positions (N, 2) and unit tangents (N, 2) at arc lengths ``a`` (linear beyond the ends);
    ``cum``: the polyline's :func:`arc_lengths` when already known."""
    if cum is None:
        cum = arc_lengths(pts)
    seg = np.diff(pts, axis=0)
    seg_len = np.maximum(np.diff(cum), 1e-9)
    j = np.clip(np.searchsorted(cum, a, side="right") - 1, 0, seg.shape[0] - 1)
    u = seg[j] / seg_len[j, None]
    pos = pts[j] + (a - cum[j])[:, None] * u
    return pos, u


class PolylineBatch:
    """Several polylines padded to one array, for (a, o) queries vectorised over all of them.

    Padding repeats the last vertex (zero-length segments, never nearest); the first and last
    real segments are extended to infinity as in :func:`to_frenet`.
    """

    def __init__(self, lines: list[NDArrayFloat]):
        if not lines:
            raise ValueError("PolylineBatch needs at least one polyline")
        n_pts = np.array([ln.shape[0] for ln in lines])
        if (n_pts < 2).any():
            raise ValueError("every polyline needs at least 2 vertices")
        m = int(n_pts.max())
        pts = np.empty((len(lines), m, 2))
        for i, ln in enumerate(lines):
            pts[i, : ln.shape[0]] = ln[:, :2]
            pts[i, ln.shape[0] :] = ln[-1, :2]
        self._setup(pts, n_pts)

    @classmethod
    def from_padded(cls, pts: NDArrayFloat, n_pts: NDArrayInt) -> PolylineBatch:
        """From polylines already padded to (L, M, 2) by repeating their last vertex; ``n_pts``
        (L,) real vertices of each (>= 2)."""
        n_pts = np.asarray(n_pts, dtype=np.int64)
        if pts.ndim != 3 or pts.shape[0] == 0 or (n_pts < 2).any():
            raise ValueError("PolylineBatch.from_padded needs (L >= 1, M, 2) and >= 2 vertices per line")
        obj = cls.__new__(cls)
        obj._setup(np.asarray(pts, dtype=np.float64), n_pts)
        return obj

    def _setup(self, pts: NDArrayFloat, n_pts: NDArrayInt) -> None:
        n_lines, m = pts.shape[0], pts.shape[1]
        self.pts = pts
        self.n_seg = n_pts - 1  # (L,)
        seg = np.diff(pts, axis=1)  # (L, S, 2)
        seg_len = np.linalg.norm(seg, axis=-1)
        s_idx = np.arange(m - 1)[None, :]
        self.real = s_idx < self.n_seg[:, None]  # (L, S)
        self.seg_len = np.where(seg_len > 0, seg_len, 1e-9)
        self.u = seg / self.seg_len[..., None]
        self.cum = np.concatenate([np.zeros((n_lines, 1)), np.cumsum(seg_len, axis=1)], axis=1)  # (L, M)
        lo = np.zeros_like(self.seg_len)
        hi = self.seg_len.copy()
        lo[:, 0] = -np.inf
        hi[np.arange(n_lines), self.n_seg - 1] = np.inf
        self.lo, self.hi = lo, hi

    def to_frenet(self, xy: NDArrayFloat) -> tuple[NDArrayFloat, NDArrayFloat]:
        """(a (L, N), o (L, N)) of points along every polyline: ``xy`` (N, 2) queried against
        all of them, or (L, N, 2), one set of points per polyline."""
        p0 = self.pts[:, :-1]  # (L, S, 2)
        per_line = xy.ndim == 3
        rel = (xy[:, :, None, :] if per_line else xy[None, :, None, :]) - p0[:, None, :, :]  # (L, N, S, 2)
        t = np.einsum("lnsk,lsk->lns", rel, self.u)
        tc = np.clip(t, self.lo[:, None, :], self.hi[:, None, :])
        foot_rel = rel - tc[..., None] * self.u[:, None, :, :]
        d2 = np.einsum("lnsk,lnsk->lns", foot_rel, foot_rel)
        d2 = np.where(self.real[:, None, :], d2, np.inf)
        j = np.argmin(d2, axis=2)  # (L, N)
        li = np.arange(self.pts.shape[0])[:, None]
        ni = np.arange(xy.shape[-2])[None, :]
        a = self.cum[li, j] + tc[li, ni, j]
        r = rel[li, ni, j]  # (L, N, 2)
        uj = self.u[li, j]
        cross = uj[..., 0] * r[..., 1] - uj[..., 1] * r[..., 0]
        return a, np.sign(cross) * np.sqrt(d2[li, ni, j])

    def to_frenet_near(
        self, xy: NDArrayFloat, a_ref: NDArrayFloat, back_m: NDArrayFloat, ahead_m: float
    ) -> tuple[NDArrayFloat, NDArrayFloat]:
        """Like :meth:`to_frenet` for per-line points (L, N, 2), searching only the segments of
        each line that overlap the arc-length window [a_ref - back_m, a_ref + ahead_m] ((L,)
        each; ``back_m`` per line or scalar). The ends of the line keep their extension to
        infinity; a point outside the window is measured against it (its nearest point on the
        window), so the window must cover where the points can project (the caller's bound)."""
        n_lines = self.pts.shape[0]
        a_ref = np.asarray(a_ref, dtype=np.float64).reshape(n_lines)
        back = np.broadcast_to(np.asarray(back_m, dtype=np.float64), (n_lines,))
        last = self.n_seg - 1
        # first segment ending at or after the window start, last one starting at or before its end
        j_lo = _rowwise_count(self.cum[:, 1:], a_ref - back, strict=True)
        j_hi = _rowwise_count(self.cum[:, :-1], a_ref + ahead_m, strict=False) - 1
        j_lo = np.clip(j_lo, 0, last)
        j_hi = np.clip(j_hi, j_lo, last)
        width = int((j_hi - j_lo).max()) + 1
        idx = np.minimum(j_lo[:, None] + np.arange(width)[None, :], j_hi[:, None])  # (L, W), repeats masked
        use = (j_lo[:, None] + np.arange(width)[None, :]) <= j_hi[:, None]
        li = np.arange(n_lines)[:, None]
        p0, u, seg_len = self.pts[li, idx], self.u[li, idx], self.seg_len[li, idx]
        f32 = np.float32  # the window is local (metres to a few hundred): float32 is ample here
        lo = np.where(idx == 0, -np.inf, 0.0).astype(f32)[:, None, :]
        hi = np.where(idx == last[:, None], np.inf, seg_len).astype(f32)[:, None, :]
        unused = np.where(use, 0.0, np.inf).astype(f32)[:, None, :]
        # component-wise (faster than einsum over a trailing axis of 2)
        xy32, p032, u32 = xy.astype(f32), p0.astype(f32), u.astype(f32)
        rx = xy32[:, :, None, 0] - p032[:, None, :, 0]  # (L, N, W)
        ry = xy32[:, :, None, 1] - p032[:, None, :, 1]
        ux, uy = u32[:, None, :, 0], u32[:, None, :, 1]
        tc = np.minimum(np.maximum(rx * ux + ry * uy, lo), hi)
        fx, fy = rx - tc * ux, ry - tc * uy
        d2 = fx * fx + fy * fy + unused
        w = np.argmin(d2, axis=2)  # (L, N) window position
        ni = np.arange(xy.shape[1])[None, :]
        j = idx[li, w]
        a = self.cum[li, j] + tc[li, ni, w].astype(np.float64)
        uj = u[li, w]
        cross = uj[..., 0] * ry[li, ni, w] - uj[..., 1] * rx[li, ni, w]
        return a, np.sign(cross) * np.sqrt(d2[li, ni, w].astype(np.float64))

    def point_and_tangent_at(self, a: NDArrayFloat) -> tuple[NDArrayFloat, NDArrayFloat]:
        """Positions and unit tangents (L, Q, 2) at arc lengths ``a`` (L, Q) of each polyline."""
        n_lines = self.pts.shape[0]
        j = _rowwise_count(self.cum[:, 1:-1], a, strict=False)  # interior vertices <= a
        j = np.minimum(j, (self.n_seg - 1)[:, None])
        li = np.arange(n_lines)[:, None]
        u = self.u[li, j]
        pos = self.pts[li, j] + (a - self.cum[li, j])[..., None] * u
        return pos, u


def _rowwise_count(rows: NDArrayFloat, values: NDArrayFloat, strict: bool) -> NDArrayFloat:
    """How many entries of each non-decreasing row of ``rows`` (L, S) are < (``strict``) or <=
    the row's values ((L,) or (L, Q); same shape out): one sorted search over all rows, row l
    shifted by l * span (values clipped to just outside the row's range: same counts)."""
    n_rows, width = rows.shape
    vals = np.asarray(values, dtype=np.float64)
    if width == 0:
        return np.zeros(vals.shape, dtype=np.int64)
    v2 = vals.reshape(n_rows, -1)
    lo, top = rows[:, :1], rows[:, -1:]
    span = float((top - lo).max()) + 4.0
    shift = span * np.arange(n_rows)[:, None]
    keys = (rows - lo + shift).ravel()
    q = np.clip(v2 - lo, -1.0, top - lo + 1.0) + shift
    out = np.searchsorted(keys, q.ravel(), side="left" if strict else "right").reshape(v2.shape)
    return (out - width * np.arange(n_rows)[:, None]).reshape(vals.shape)
