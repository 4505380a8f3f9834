"""``best``: lane-anchored proposals with a learned scorer / refiner (ours).

Proposals: for each of up to ``n_candidates`` map candidate centerlines, plus two map-free
"kinematic lanes" (the straight line of the current heading and the constant-turn-rate arc of
the last second), ``n_profiles`` longitudinal speed profiles in that lane's curvilinear (a, o)
frame: constant acceleration from the agent's current along-lane speed (speed floored at 0,
i.e. the agent may stop), the lateral offset decaying towards the lane centre. They are
evaluated at the sequence's own future timestamps (irregular in about half the CSVs).

Model (~0.2 M parameters, CPU): MLP encoders of the agent history (agent-centric frame: last
observed point at the origin, heading on +x), of the nearest neighbours (max-pooled) and of
each lane (the agent's history in that lane's (a, o) frame + the lane's shape ahead), fused per
lane with the context of all lanes, then a small head per proposal giving a score and a
residual trajectory (along / across the anchor's local tangent). Training (winner-takes-all):
the proposal whose refined trajectory is closest to the ground truth is regressed (smooth L1)
and is the target of a cross-entropy over all proposals (``assign="anchor"``: the closest
anchor, MultiPath-style). Inference: K modes chosen to minimise the expected final
displacement error under the model's distribution (:func:`select_modes`), each with the
probability mass of the proposals it stands for.

Trained by ``argo-train-forecaster --model best`` on the AGENT tracks of the training split and
on the other fully observed moving tracks of the same CSVs (:mod:`.augment`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from argo_common.core.typing import NDArrayFloat
from argo_forecaster.core.features import future_times_s
from argo_forecaster.core.learned.errors import MapRequiredError
from argo_forecaster.core.learned.geometry import PolylineBatch, from_frame, heading_from_history, to_frame
from argo_forecaster.core.learned.mapctx import CandidateCenterlineMap, candidate_centerlines
from argo_forecaster.core.learned.scene import fixed_length_scene
from argo_forecaster.core.learned.social import align_others
from argo_forecaster.core.learned.training import FitConfig, FitResult, fit
from argo_forecaster.core.types import OBS_LEN, PRED_LEN, Forecast, ObservedScene, Sequence

#: arc lengths (m, relative to the agent's projection) at which a lane's shape is sampled
LANE_SAMPLES_M = np.array([-20.0, -10.0, 0.0, 5.0, 10.0, 15.0, 20.0, 30.0, 40.0, 50.0, 65.0, 80.0])
POS_SCALE_M = 20.0
SPEED_SCALE_MPS = 10.0


@dataclass
class LaneAnchorHParams:
    n_candidates: int = 6
    accelerations_mps2: tuple[float, ...] = (-4.0, -2.5, -1.2, -0.4, 0.3, 1.0, 2.0)
    lateral_decay_s: float = 2.0
    n_neighbours: int = 8
    hidden: int = 128
    dropout: float = 0.0
    epochs: int = 25
    batch_size: int = 128
    lr: float = 3e-3
    weight_decay: float = 1e-4
    reg_weight: float = 1.0
    nms_distance_m: float = 1.5
    #: training target: the proposal whose refined trajectory ("prediction", winner-takes-all)
    #: or whose anchor ("anchor", MultiPath) is closest to the ground truth
    assign: str = "prediction"
    #: > 0: the score is trained towards softmax(-endpoint error / soft_target_m) over the
    #: proposals instead of the single winner
    soft_target_m: float = 0.0
    #: how K modes are picked from the scored proposals (see :func:`select_modes`)
    selection: str = "expected_fde"
    augment_mirror: bool = False

    def __post_init__(self) -> None:
        self.accelerations_mps2 = tuple(float(a) for a in self.accelerations_mps2)

    @property
    def n_lanes(self) -> int:
        return self.n_candidates + 2

    @property
    def n_profiles(self) -> int:
        return len(self.accelerations_mps2)


HIST_DIM = 5  # x, y, vx, vy, t (agent frame, scaled)
NBR_DIM = 7  # pos now, vel now, pos 1 s ago, present 1 s ago
LANE_DIM = 2 * OBS_LEN + 2 * LANE_SAMPLES_M.shape[0] + 2  # history (a, o), shape ahead, kinematic flag, rank
ANCHOR_DIM = 5  # acceleration, v0, end point (x, y), stop flag


# --- features (numpy, per scene; every array in the agent frame) ------------------------------
def _kinematic_lanes(obs_local: NDArrayFloat, t: NDArrayFloat) -> list[NDArrayFloat]:
    """Straight line along +x and the constant-turn-rate arc of the last second (agent frame)."""
    s = np.linspace(-60.0, 120.0, 91)
    straight = np.stack([s, np.zeros_like(s)], axis=1)
    k = max(OBS_LEN - 11, 0)
    d_old = obs_local[k + 1] - obs_local[k]
    dist = float(np.linalg.norm(obs_local[-1] - obs_local[k]))
    if dist < 2.0 or np.linalg.norm(d_old) < 1e-3:
        return [straight, straight.copy()]
    yaw_old = np.arctan2(d_old[1], d_old[0])
    curvature = np.clip(-yaw_old / max(dist, 1e-3), -0.1, 0.1)  # heading change per metre
    sp = np.linspace(0.0, 120.0, 61)
    yaw = curvature * sp
    # integrate the arc (midpoint rule) forward; straight behind the agent
    step = np.diff(sp)
    mid = 0.5 * (yaw[1:] + yaw[:-1])
    fwd = np.concatenate(
        [[[0.0, 0.0]], np.cumsum(np.stack([np.cos(mid), np.sin(mid)], 1) * step[:, None], 0)]
    )
    back = np.stack([np.linspace(-60.0, -2.0, 30), np.zeros(30)], axis=1)
    return [straight, np.concatenate([back, fwd], axis=0)]


def _along_speed(a: NDArrayFloat, t: NDArrayFloat) -> NDArrayFloat:
    """(L,) least-squares slopes (>= 0) of a(t) (L, T) over the last second."""
    sel = t >= t[-1] - 1.0 - 1e-6
    if sel.sum() < 2:
        sel = np.ones_like(t, dtype=bool)
    tt = t[sel] - t[sel].mean()
    den = float(np.sum(tt * tt))
    if den <= 1e-9:
        return np.zeros(a.shape[0])
    aa = a[:, sel] - a[:, sel].mean(axis=1, keepdims=True)
    return np.maximum(aa @ tt / den, 0.0)


def scene_features(
    scene: ObservedScene, lines_city: list[NDArrayFloat], hp: LaneAnchorHParams, mirror: bool = False
) -> dict[str, Any]:
    """The model inputs of one scene (see the module docstring); ``mirror`` flips y (augmentation)."""
    scene = fixed_length_scene(scene)
    ts, obs = scene.agent.timestamps_s, scene.agent.xy
    origin = obs[-1].copy()
    angle = float(heading_from_history(obs[None])[0])
    o_, a_ = origin[None], np.array([angle])
    obs_l = to_frame(obs[None], o_, a_)[0]
    if lines_city:  # one transform for all lines
        cat = to_frame(np.concatenate(lines_city)[None], o_, a_)[0]
        lines = np.split(cat, np.cumsum([len(cl) for cl in lines_city])[:-1])
    else:
        lines = []
    others = align_others(scene)  # (N_o, T, 2), NaN when absent
    if others.shape[1] != obs.shape[0]:
        others = np.full((0, OBS_LEN, 2), np.nan)
    others_l = (
        to_frame(others, np.repeat(o_, others.shape[0], 0), np.repeat(a_, others.shape[0]))
        if others.shape[0]
        else others
    )
    if mirror:
        flip = np.array([1.0, -1.0])
        obs_l = obs_l * flip
        lines = [cl * flip for cl in lines]
        others_l = others_l * flip
    t_rel = ts - ts[-1]
    tau = future_times_s(scene)

    # agent history
    dt = np.maximum(np.diff(ts), 1e-3)
    vel = np.diff(obs_l, axis=0) / dt[:, None]
    vel = np.concatenate([vel[:1], vel], axis=0)
    hist = np.concatenate([obs_l / POS_SCALE_M, vel / SPEED_SCALE_MPS, t_rel[:, None] / 2.0], axis=1)

    # neighbours: present at the last step, nearest first
    nbr = np.zeros((hp.n_neighbours, NBR_DIM))
    nbr_mask = np.zeros(hp.n_neighbours, dtype=bool)
    if others_l.shape[0]:
        now = others_l[:, -1]
        ok = np.isfinite(now[:, 0])
        idx = np.flatnonzero(ok)
        if idx.size:
            d = np.linalg.norm(now[idx], axis=1)
            idx = idx[np.argsort(d, kind="stable")][: hp.n_neighbours]
            prev = others_l[idx, -2]
            v = np.where(np.isfinite(prev), (now[idx] - prev) / dt[-1], 0.0)
            back_i = max(OBS_LEN - 11, 0)
            past = others_l[idx, back_i]
            has_past = np.isfinite(past[:, 0])
            past = np.where(np.isfinite(past), past, now[idx])
            n = idx.size
            nbr[:n, 0:2] = now[idx] / POS_SCALE_M
            nbr[:n, 2:4] = v / SPEED_SCALE_MPS
            nbr[:n, 4:6] = past / POS_SCALE_M
            nbr[:n, 6] = has_past
            nbr_mask[:n] = True

    # lanes: candidates (map order) then the two kinematic lanes
    all_lines = lines[: hp.n_candidates]
    n_map = len(all_lines)
    kin = _kinematic_lanes(obs_l, ts)
    slots = [*range(n_map), hp.n_candidates, hp.n_candidates + 1]
    all_lines = [*all_lines, *kin]
    L, M = hp.n_lanes, hp.n_profiles
    lane_feat = np.zeros((L, LANE_DIM))
    lane_mask = np.zeros(L, dtype=bool)
    anchors = np.zeros((L, M, PRED_LEN, 2))
    tangents = np.zeros((L, M, PRED_LEN, 2))
    tangents[..., 0] = 1.0
    anchor_feat = np.zeros((L, M, ANCHOR_DIM))
    acc = np.asarray(hp.accelerations_mps2)
    n_s = LANE_SAMPLES_M.shape[0]
    batch = PolylineBatch(all_lines)
    slots_a = np.asarray(slots)
    a_all, o_all = batch.to_frenet(obs_l)  # (n, T_obs)
    a_last, o_last = a_all[:, -1], o_all[:, -1]
    v0 = _along_speed(a_all, t_rel)  # (n,)
    # speed profiles: constant acceleration, speed floored at 0
    with np.errstate(divide="ignore"):
        t_stop = np.where(acc[None, :] < 0, v0[:, None] / np.maximum(-acc[None, :], 1e-6), np.inf)  # (n, M)
    te = np.minimum(tau[None, None, :], t_stop[..., None])  # (n, M, T)
    s = v0[:, None, None] * te + 0.5 * acc[None, :, None] * te**2
    query = np.concatenate(
        [a_last[:, None] + LANE_SAMPLES_M[None, :], a_last[:, None] + s.reshape(len(slots), -1)], 1
    )
    pos, tan = batch.point_and_tangent_at(query)
    shape_xy, pos, tan = pos[:, :n_s], pos[:, n_s:], tan[:, n_s:]
    off = np.tile(o_last[:, None] * np.exp(-tau / hp.lateral_decay_s)[None, :], (1, M))  # (n, M*T)
    pos = pos + off[..., None] * np.stack([-tan[..., 1], tan[..., 0]], axis=-1)
    lane_feat[slots_a, : 2 * OBS_LEN] = np.concatenate(
        [(a_all - a_last[:, None]) / POS_SCALE_M, o_all / 2.0], 1
    )
    lane_feat[slots_a, 2 * OBS_LEN : -2] = (shape_xy / POS_SCALE_M).reshape(len(slots), -1)
    lane_feat[slots_a, -2] = (slots_a >= hp.n_candidates).astype(float)
    lane_feat[slots_a, -1] = np.where(slots_a < hp.n_candidates, slots_a, 0) / max(hp.n_candidates, 1)
    lane_mask[slots_a] = True
    anchors[slots_a] = pos.reshape(len(slots), M, PRED_LEN, 2)
    tangents[slots_a] = tan.reshape(len(slots), M, PRED_LEN, 2)
    anchor_feat[slots_a, :, 0] = acc[None, :] / 3.0
    anchor_feat[slots_a, :, 1] = v0[:, None] / SPEED_SCALE_MPS
    anchor_feat[slots_a, :, 2:4] = anchors[slots_a, :, -1] / (2 * POS_SCALE_M)
    anchor_feat[slots_a, :, 4] = np.isfinite(t_stop) & (t_stop < tau[-1])
    return {
        "hist": hist,
        "nbr": nbr,
        "nbr_mask": nbr_mask,
        "lane_feat": lane_feat,
        "lane_mask": lane_mask,
        "anchors": anchors,
        "tangents": tangents,
        "anchor_feat": anchor_feat,
        "origin": origin,
        "angle": angle,
        "mirror": mirror,
    }


def stack_features(items: list[dict[str, Any]]) -> dict[str, NDArrayFloat]:
    return {k: np.stack([np.asarray(it[k]) for it in items]) for k in items[0]}


# --- the network ------------------------------------------------------------------------------
def _mlp(*sizes: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(nn.LayerNorm(sizes[i + 1]))
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class LaneAnchorNet(nn.Module):
    def __init__(self, hp: LaneAnchorHParams):
        super().__init__()
        h = hp.hidden
        self.n_lanes, self.n_profiles = hp.n_lanes, hp.n_profiles
        self.hist_enc = _mlp(OBS_LEN * HIST_DIM, h, h)
        self.nbr_enc = _mlp(NBR_DIM + 2 * HIST_DIM, h // 2, h // 2)
        self.lane_enc = _mlp(LANE_DIM, h, h)
        self.profile_emb = nn.Embedding(hp.n_profiles, 16)
        self.fuse = _mlp(h + h // 2 + 2 * h, 2 * h, h)
        self.head = _mlp(h + ANCHOR_DIM + 16, h, 1 + 2 * PRED_LEN)
        self.dropout = nn.Dropout(hp.dropout)

    def forward(self, b: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """(logits (B, L*M) with invalid lanes at -inf, refined trajectories (B, L*M, T, 2))."""
        hist = b["hist"]
        bsz = hist.shape[0]
        L, M = self.n_lanes, self.n_profiles
        agent = self.hist_enc(hist.reshape(bsz, -1))
        now = hist[:, -1:, :].expand(-1, b["nbr"].shape[1], -1)
        nb = self.nbr_enc(torch.cat([b["nbr"], now, hist[:, :1, :].expand_as(now)], dim=-1))
        nb = torch.where(b["nbr_mask"][..., None], nb, torch.full_like(nb, -1e4)).amax(dim=1)
        nb = torch.where(b["nbr_mask"].any(dim=1, keepdim=True), nb, torch.zeros_like(nb))
        lane = self.lane_enc(b["lane_feat"])  # (B, L, h)
        ctx = torch.where(b["lane_mask"][..., None], lane, torch.full_like(lane, -1e4)).amax(dim=1)
        fused = self.fuse(
            torch.cat(
                [
                    agent[:, None].expand(-1, L, -1),
                    nb[:, None].expand(-1, L, -1),
                    lane,
                    ctx[:, None].expand(-1, L, -1),
                ],
                dim=-1,
            )
        )  # (B, L, h)
        fused = self.dropout(torch.relu(fused))
        prof = self.profile_emb.weight[None, None].expand(bsz, L, -1, -1)  # (B, L, M, 16)
        feats = torch.cat([fused[:, :, None].expand(-1, -1, M, -1), b["anchor_feat"], prof], dim=-1)
        out = self.head(feats)  # (B, L, M, 1 + 2T)
        logits = out[..., 0].reshape(bsz, L * M)
        valid = b["lane_mask"][:, :, None].expand(-1, -1, M).reshape(bsz, L * M)
        logits = torch.where(valid, logits, torch.full_like(logits, -1e9))
        res = out[..., 1:].reshape(bsz, L, M, PRED_LEN, 2)
        tan = b["tangents"]
        nrm = torch.stack([-tan[..., 1], tan[..., 0]], dim=-1)
        traj = b["anchors"] + res[..., :1] * tan + res[..., 1:] * nrm
        return logits, traj.reshape(bsz, L * M, PRED_LEN, 2)


def _target_index(traj: torch.Tensor, valid: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    """(B,) the proposal (B, P, T, 2) closest to the ground truth (mean + final error)."""
    err = torch.linalg.norm(traj.detach() - gt[:, None], dim=-1)  # (B, P, T)
    cost = err.mean(dim=-1) + err[..., -1]
    cost = torch.where(valid, cost, torch.full_like(cost, 1e9))
    return cost.argmin(dim=1)


class LaneAnchorForecaster:
    """``best`` (see the module docstring)."""

    name = "best"

    def __init__(
        self, hparams: LaneAnchorHParams | None = None, map_api: CandidateCenterlineMap | None = None
    ):
        self.hparams = hparams or LaneAnchorHParams()
        self.map_api = map_api
        self.net = LaneAnchorNet(self.hparams)
        self.net.eval()

    def config(self) -> dict[str, Any]:
        hp = asdict(self.hparams)
        hp["accelerations_mps2"] = list(hp["accelerations_mps2"])
        return {"hparams": hp}

    @classmethod
    def from_config(
        cls, config: dict[str, Any], map_api: CandidateCenterlineMap | None = None
    ) -> LaneAnchorForecaster:
        return cls(LaneAnchorHParams(**config["hparams"]), map_api)

    def _lines(self, scene: ObservedScene) -> list[NDArrayFloat]:
        if self.map_api is None:
            raise MapRequiredError(f"{self.name} needs a map (--map PATH)")
        return candidate_centerlines(self.map_api, scene, self.hparams.n_candidates)

    def features(self, scenes: list[ObservedScene], mirror: bool = False) -> dict[str, NDArrayFloat]:
        return stack_features([scene_features(s, self._lines(s), self.hparams, mirror) for s in scenes])

    # training ---------------------------------------------------------------------------------
    def training_tensors(self, seqs: list[Sequence], progress: bool = False) -> dict[str, torch.Tensor]:
        items, gts = [], []
        it: Any = seqs
        if progress:
            from tqdm import tqdm

            it = tqdm(seqs, desc="best: features", unit="seq")
        for s in it:
            lines = self._lines(s.scene)
            mirrors = (False, True) if self.hparams.augment_mirror else (False,)
            for mirror in mirrors:
                f = scene_features(s.scene, lines, self.hparams, mirror)
                g = to_frame(s.gt_future_xy[None], f["origin"][None], np.array([f["angle"]]))[0]
                if mirror:
                    g = g * np.array([1.0, -1.0])
                items.append(f)
                gts.append(g)
        feats = stack_features(items)
        tensors = {
            k: torch.as_tensor(v, dtype=torch.float32)
            for k, v in feats.items()
            if k not in ("origin", "angle", "mirror")
        }
        for k in ("nbr_mask", "lane_mask"):
            tensors[k] = torch.as_tensor(feats[k], dtype=torch.bool)
        tensors["gt"] = torch.as_tensor(np.stack(gts), dtype=torch.float32)
        return tensors

    def fit(
        self, seqs: list[Sequence], seed: int = 0, progress: bool = False, num_threads: int = 2
    ) -> FitResult:
        tensors = self.training_tensors(seqs, progress)
        return self.fit_tensors(tensors, seed, progress, num_threads)

    def fit_tensors(
        self, tensors: dict[str, torch.Tensor], seed: int = 0, progress: bool = False, num_threads: int = 2
    ) -> FitResult:
        torch.manual_seed(seed)
        self.net = LaneAnchorNet(self.hparams)
        hp = self.hparams
        L, M = hp.n_lanes, hp.n_profiles

        def loss_fn(net: nn.Module, b: dict[str, torch.Tensor]) -> torch.Tensor:
            logits, traj = net(b)
            bsz = logits.shape[0]
            valid = b["lane_mask"][:, :, None].expand(-1, -1, M).reshape(bsz, L * M)
            ref = traj if hp.assign == "prediction" else b["anchors"].reshape(bsz, L * M, PRED_LEN, 2)
            target = _target_index(ref, valid, b["gt"])
            if hp.soft_target_m > 0:  # soft targets: proposals ending near the truth share the credit
                end_err = torch.linalg.norm(ref.detach()[:, :, -1] - b["gt"][:, None, -1], dim=-1)
                q = torch.softmax(
                    torch.where(valid, -end_err / hp.soft_target_m, torch.full_like(end_err, -1e9)), 1
                )
                cls = -(q * torch.log_softmax(logits, dim=1)).sum(dim=1).mean()
            else:
                cls = nn.functional.cross_entropy(logits, target)
            chosen = traj[torch.arange(bsz), target]
            reg = nn.functional.smooth_l1_loss(chosen, b["gt"], beta=1.0)
            return cls + hp.reg_weight * reg

        cfg = FitConfig(
            hp.epochs, hp.batch_size, hp.lr, weight_decay=hp.weight_decay, seed=seed, num_threads=num_threads
        )
        return fit(self.net, loss_fn, tensors, cfg, progress=progress, desc="best")

    # inference --------------------------------------------------------------------------------
    def _decode(self, feats: dict[str, NDArrayFloat]) -> tuple[NDArrayFloat, NDArrayFloat]:
        b = {
            k: torch.as_tensor(v, dtype=torch.float32)
            for k, v in feats.items()
            if k not in ("origin", "angle", "mirror")
        }
        for k in ("nbr_mask", "lane_mask"):
            b[k] = torch.as_tensor(feats[k], dtype=torch.bool)
        with torch.no_grad():
            logits, traj = self.net(b)
            prob = torch.softmax(logits, dim=1)
        return prob.numpy().astype(np.float64), traj.numpy().astype(np.float64)

    def predict_batch(self, scenes: list[ObservedScene], k: int) -> list[Forecast]:
        if not scenes:
            return []
        feats = self.features(scenes)
        prob, traj = self._decode(feats)
        city = from_frame(traj.reshape(len(scenes), -1, 2), feats["origin"], feats["angle"]).reshape(
            traj.shape
        )
        hp = self.hparams
        return [
            select_modes(city[i], prob[i], k, hp.nms_distance_m, hp.selection) for i in range(len(scenes))
        ]

    def predict(self, scene: ObservedScene, k: int) -> Forecast:
        return self.predict_batch([scene], k)[0]


def select_modes(
    traj: NDArrayFloat, prob: NDArrayFloat, k: int, nms_distance_m: float, method: str = "expected_fde"
) -> Forecast:
    """``k`` of the proposals (P, T, 2) with their probabilities (P,).

    ``"expected_fde"``: greedily the set that minimises the expected final displacement error
    under the model's own distribution, E_i[min_j |end_i - end_j|] (weights ``prob``); the
    first pick is the probability-weighted medoid of the endpoints (the best single guess for
    minFDE), each mode then gets the probability mass of the proposals nearest to it.
    ``"nms"``: the most probable proposals whose endpoints are ``nms_distance_m`` apart
    (refilled with the next best when too few survive), probabilities renormalised.
    Either way the result is ordered most probable first.
    """
    valid = np.flatnonzero(prob > 0)
    k = min(k, valid.size)
    ends = traj[valid, -1]
    p = prob[valid] / prob[valid].sum()
    if method == "expected_fde":
        d = np.linalg.norm(ends[:, None, :] - ends[None, :, :], axis=-1)  # (P, P)
        current = np.full(valid.size, np.inf)
        kept: list[int] = []
        for _ in range(k):
            cost = (np.minimum(current[:, None], d) * p[:, None]).sum(axis=0)  # per candidate j
            cost[kept] = np.inf
            j = int(np.argmin(cost))
            kept.append(j)
            current = np.minimum(current, d[:, j])
        owner = np.argmin(d[:, kept], axis=1)
        mass = np.bincount(owner, weights=p, minlength=len(kept))
    elif method == "nms":
        order = np.argsort(-p, kind="stable")
        kept = []
        for j in order:
            if len(kept) == k:
                break
            if all(np.linalg.norm(ends[j] - ends[i]) >= nms_distance_m for i in kept):
                kept.append(int(j))
        for j in order:
            if len(kept) == k:
                break
            if int(j) not in kept:
                kept.append(int(j))
        mass = p[kept]
    else:
        raise ValueError(f"unknown mode selection {method!r} (expected_fde | nms)")
    probs: NDArrayFloat = np.asarray(mass, dtype=np.float64)
    probs = probs / probs.sum() if probs.sum() > 0 else np.full(len(kept), 1.0 / len(kept))
    order = np.argsort(-probs, kind="stable")
    idx = valid[np.asarray(kept)[order]]
    return Forecast(traj[idx], probs[order])
