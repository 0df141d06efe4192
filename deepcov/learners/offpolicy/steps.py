"""Pieces the off-policy learners' hooks share: a clipped gradient step with its target update, and TorchRL's
Collector from where a run stands to its end."""

from __future__ import annotations

import torch
from torchrl.collectors import Collector


def gradient_step(total: torch.Tensor, optim, parameters, max_grad_norm: float, target, lr: float | None = None):
    """Backward ``total``, clip the gradient norm of ``parameters``, step ``optim`` (at ``lr`` where given) and
    the target network(s) (``SoftUpdate`` / ``HardUpdate``)."""
    optim.zero_grad()
    total.backward()
    torch.nn.utils.clip_grad_norm_(parameters, max_grad_norm)
    if lr is not None:
        for group in optim.param_groups:
            group["lr"] = lr
    optim.step()
    target.step()


def collector(env, policy, c, frames: int, end: int, device) -> Collector:
    """A Collector from ``frames`` to ``end`` (whole batches) with ``c``'s (CollectorSettings) random start; a
    resumed run's random frames are those it has not made yet."""
    per_batch = c.frames_per_batch
    return Collector(
        env,
        policy,
        frames_per_batch=per_batch,
        total_frames=_round_up(max(end - frames, 1), per_batch),
        init_random_frames=_round_up(max(c.init_random_frames - frames, 0), per_batch),
        device=device,
        storing_device=device,
        auto_register_policy_transforms=False,
    )


def _round_up(n: int, k: int) -> int:
    return -(-n // k) * k
