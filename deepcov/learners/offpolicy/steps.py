"""Pieces the off-policy learners' hooks share: a clipped gradient step with its target update, TorchRL's
Collector as a batch stream for ``collect``, and ε-greedy annealed in closed form."""

from __future__ import annotations

import torch
from torchrl.collectors import Collector
from torchrl.modules import EGreedyModule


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


def anneal(egreedy: EGreedyModule, frames: int) -> None:
    """epsilon after ``frames`` steps, in closed form: the value ``EGreedyModule.step(frames)`` reaches
    through ``frames`` tensor updates (2-3 ms per 256-frame batch)."""
    done = min(frames / egreedy.annealing_num_steps, 1.0)
    egreedy.eps.fill_(
        max(egreedy.eps_end.item(), egreedy.eps_init.item() - (egreedy.eps_init - egreedy.eps_end).item() * done)
    )


def _round_up(n: int, k: int) -> int:
    return -(-n // k) * k
