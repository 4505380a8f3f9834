"""Deterministic CPU training loop shared by every learned method."""

from __future__ import annotations

import math
import random
from collections.abc import Callable
from dataclasses import dataclass

import torch

LossFn = Callable[[torch.nn.Module, dict[str, torch.Tensor]], torch.Tensor]


def make_deterministic(seed: int, num_threads: int = 2) -> torch.Generator:
    """Seed python, numpy and torch; deterministic kernels; ``num_threads`` CPU threads.

    On a busy machine OpenMP's spinning worker threads make tiny models 10-30x slower; the CLIs
    set ``OMP_WAIT_POLICY=PASSIVE`` before importing torch (see ``argo_forecaster.train``).
    """
    random.seed(seed)
    torch.manual_seed(seed)
    torch.use_deterministic_algorithms(True)
    torch.set_num_threads(num_threads)
    gen = torch.Generator()
    gen.manual_seed(seed)
    return gen


@dataclass
class FitConfig:
    epochs: int = 30
    batch_size: int = 64
    lr: float = 3e-3
    weight_decay: float = 0.0
    clip_grad_norm: float = 1.0
    seed: int = 0
    num_threads: int = 2


@dataclass
class FitResult:
    epoch_losses: list[float]

    @property
    def final_loss(self) -> float:
        return self.epoch_losses[-1] if self.epoch_losses else float("nan")


def fit(
    model: torch.nn.Module,
    loss_fn: LossFn,
    tensors: dict[str, torch.Tensor],
    cfg: FitConfig,
    *,
    progress: bool = False,
    desc: str = "training",
) -> FitResult:
    """AdamW, warm-up + cosine schedule, over shuffled mini-batches of ``tensors`` (all first-dim aligned).

    Deterministic for ``cfg.seed``; torch's global deterministic-algorithms flag and thread
    count are restored afterwards (other code in the process keeps its own settings).
    """
    was_deterministic, threads_before = torch.are_deterministic_algorithms_enabled(), torch.get_num_threads()
    try:
        return _fit(model, loss_fn, tensors, cfg, progress, desc)
    finally:
        torch.use_deterministic_algorithms(was_deterministic)
        torch.set_num_threads(threads_before)


def _fit(
    model: torch.nn.Module,
    loss_fn: LossFn,
    tensors: dict[str, torch.Tensor],
    cfg: FitConfig,
    progress: bool,
    desc: str,
) -> FitResult:
    gen = make_deterministic(cfg.seed, cfg.num_threads)
    n = next(iter(tensors.values())).shape[0]
    if n == 0:
        raise ValueError("no training samples")
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    steps_per_epoch = (n + cfg.batch_size - 1) // cfg.batch_size
    total_steps = max(cfg.epochs * steps_per_epoch, 1)
    warmup = max(total_steps // 20, 1)

    def lr_factor(step: int) -> float:  # linear warm-up, then cosine decay to 1 %
        if step < warmup:
            return (step + 1) / warmup
        progress_frac = (step - warmup) / max(total_steps - warmup, 1)
        return 0.01 + 0.99 * 0.5 * (1.0 + math.cos(math.pi * min(progress_frac, 1.0)))

    sched = torch.optim.lr_scheduler.LambdaLR(opt, lr_factor)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=cfg.epochs, desc=desc, unit="epoch")
    losses: list[float] = []
    model.train()
    try:
        for _ in range(cfg.epochs):
            perm = torch.randperm(n, generator=gen)
            total, count = 0.0, 0
            for b in range(steps_per_epoch):
                idx = perm[b * cfg.batch_size : (b + 1) * cfg.batch_size]
                batch = {k: v[idx] for k, v in tensors.items()}
                loss = loss_fn(model, batch)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                if cfg.clip_grad_norm > 0:
                    torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.clip_grad_norm)
                opt.step()
                sched.step()
                total += float(loss.detach()) * idx.shape[0]
                count += idx.shape[0]
            losses.append(total / count)
            if bar is not None:
                bar.set_postfix(loss=f"{losses[-1]:.4f}")
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    model.eval()
    return FitResult(losses)
