"""``best``: lane-anchored proposals with a learned scorer / refiner (ours).

Proposals: for each of up to ``n_candidates`` map candidate centerlines, plus two map-free
"kinematic lanes" (the straight line of the current heading and the constant-turn-rate arc of
the last second), ``n_profiles`` longitudinal speed profiles in that lane's curvilinear (a, o)
frame: constant acceleration from the agent's current along-lane speed (speed floored at 0,
i.e. the agent may stop), the lateral offset decaying towards the lane centre. They are
evaluated at the sequence's own future timestamps (irregular in about half the CSVs).

Model (~0.3 M parameters, CPU): MLP encoders of the agent history (agent-centric frame: last
observed point at the origin, heading on +x), of the nearest neighbours (max-pooled) and of
each lane (the agent's history in that lane's (a, o) frame + the lane's shape ahead), then a
shared MLP per proposal giving a score and a residual trajectory (along / across the anchor's
local tangent). Training (MultiPath-style): the proposal whose anchor is closest to the ground
truth is the target of a cross-entropy over all proposals and of a smooth-L1 regression of its
residual. Inference: the K highest-scoring refined proposals after non-maximum suppression of
near-duplicate endpoints, probabilities the renormalised softmax scores.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from argo_common.core.typing import NDArrayFloat
from argo_forecaster.core.features import future_times_s, resample_uniform
from argo_forecaster.core.learned.errors import MapRequiredError
from argo_forecaster.core.learned.geometry import (
    arc_lengths,
    from_frame,
    heading_from_history,
    point_and_tangent_at,
    to_frame,
    to_frenet,
)
from argo_forecaster.core.learned.mapctx import CandidateCenterlineMap, candidate_centerlines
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
    accelerations_mps2: tuple[float, ...] = (-3.0, -1.2, 0.0, 0.8, 2.0)
    lateral_decay_s: float = 2.0
    n_neighbours: int = 8
    hidden: int = 96
    dropout: float = 0.1
    epochs: int = 15
    batch_size: int = 128
    lr: float = 2e-3
    weight_decay: float = 1e-4
    reg_weight: float = 1.0
    nms_distance_m: float = 1.5
    #: training target: the proposal whose refined trajectory ("prediction", winner-takes-all)
    #: or whose anchor ("anchor", MultiPath) is closest to the ground truth
    assign: str = "prediction"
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
def _obs(scene: ObservedScene) -> tuple[NDArrayFloat, NDArrayFloat]:
    ts, xy = scene.agent.timestamps_s, scene.agent.xy
    if xy.shape[0] == OBS_LEN:
        return ts, xy
    xy = resample_uniform(ts, xy, OBS_LEN)
    return ts[-1] - 0.1 * np.arange(OBS_LEN - 1, -1, -1), xy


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


def _along_speed(a: NDArrayFloat, t: NDArrayFloat) -> float:
    """Least-squares slope of a(t) over the last second (>= 0)."""
    sel = t >= t[-1] - 1.0 - 1e-6
    if sel.sum() < 2:
        sel = np.ones_like(t, dtype=bool)
    tt, aa = t[sel] - t[sel].mean(), a[sel] - a[sel].mean()
    den = float(np.sum(tt * tt))
    return max(float(np.sum(tt * aa) / den), 0.0) if den > 1e-9 else 0.0


def scene_features(
    scene: ObservedScene, lines_city: list[NDArrayFloat], hp: LaneAnchorHParams, mirror: bool = False
) -> dict[str, Any]:
    """The model inputs of one scene (see the module docstring); ``mirror`` flips y (augmentation)."""
    ts, obs = _obs(scene)
    origin = obs[-1].copy()
    angle = float(heading_from_history(obs[None])[0])
    o_, a_ = origin[None], np.array([angle])
    obs_l = to_frame(obs[None], o_, a_)[0]
    lines = [to_frame(cl[None], o_, a_)[0] for cl in lines_city]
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
    for slot, line in zip(slots, all_lines):
        cum = arc_lengths(line)
        a, o = to_frenet(obs_l, line, cum)
        a_last, o_last = a[-1], o[-1]
        v0 = _along_speed(a, t_rel)
        # speed profiles: constant acceleration, speed floored at 0
        t_stop = np.where(acc < 0, v0 / np.maximum(-acc, 1e-6), np.inf)  # (M,)
        te = np.minimum(tau[None, :], t_stop[:, None])  # (M, T)
        s = v0 * te + 0.5 * acc[:, None] * te**2
        query = np.concatenate([a_last + LANE_SAMPLES_M, (a_last + s).reshape(-1)])
        pos, tan = point_and_tangent_at(query, line, cum)
        shape_xy, pos, tan = pos[:n_s], pos[n_s:], tan[n_s:]
        off = np.tile(o_last * np.exp(-tau / hp.lateral_decay_s), M)
        pos = pos + off[:, None] * np.stack([-tan[:, 1], tan[:, 0]], axis=1)
        lane_feat[slot, : 2 * OBS_LEN] = np.concatenate([(a - a_last) / POS_SCALE_M, o / 2.0])
        lane_feat[slot, 2 * OBS_LEN : -2] = (shape_xy / POS_SCALE_M).reshape(-1)
        lane_feat[slot, -2] = float(slot >= hp.n_candidates)
        lane_feat[slot, -1] = (slot if slot < hp.n_candidates else 0) / max(hp.n_candidates, 1)
        lane_mask[slot] = True
        anchors[slot] = pos.reshape(M, PRED_LEN, 2)
        tangents[slot] = tan.reshape(M, PRED_LEN, 2)
        anchor_feat[slot, :, 0] = acc / 3.0
        anchor_feat[slot, :, 1] = v0 / SPEED_SCALE_MPS
        anchor_feat[slot, :, 2:4] = anchors[slot, :, -1] / (2 * POS_SCALE_M)
        anchor_feat[slot, :, 4] = np.isfinite(t_stop) & (t_stop < tau[-1])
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
        return [select_modes(city[i], prob[i], k, self.hparams.nms_distance_m) for i in range(len(scenes))]

    def predict(self, scene: ObservedScene, k: int) -> Forecast:
        return self.predict_batch([scene], k)[0]


def select_modes(traj: NDArrayFloat, prob: NDArrayFloat, k: int, nms_distance_m: float) -> Forecast:
    """The ``k`` most probable proposals (P, T, 2) whose endpoints are ``nms_distance_m`` apart
    (relaxed when too few survive); probabilities renormalised over the kept ones."""
    order = np.argsort(-prob, kind="stable")
    order = order[prob[order] > 0]
    kept: list[int] = []
    ends = traj[:, -1]
    for j in order:
        if len(kept) == k:
            break
        if all(np.linalg.norm(ends[j] - ends[i]) >= nms_distance_m for i in kept):
            kept.append(int(j))
    for j in order:  # fewer distinct modes than k: fill with the next best
        if len(kept) == k:
            break
        if int(j) not in kept:
            kept.append(int(j))
    p = prob[kept]
    p = p / p.sum() if p.sum() > 0 else np.full(len(kept), 1.0 / len(kept))
    return Forecast(traj[kept], p)
