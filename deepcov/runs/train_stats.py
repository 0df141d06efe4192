"""Running sums between two scalar logs of a training loop (the metrics vocabulary, ``deepcov.runs.metrics``):
finished episodes' returns and lengths, named losses, frames and the seconds spent collecting and learning."""

from __future__ import annotations

import torch

from deepcov.runs.metrics import MetricsLogger


class TrainingStats:
    """Gathered between two ``log`` calls: ``episodes`` of the finished episodes, ``loss(name, value)`` of each
    gradient step's losses (logged as ``losses/<name>``, their mean), ``timing`` of each batch."""

    def __init__(self):
        self._clear()

    def _clear(self) -> None:
        self.returns: list[torch.Tensor] = []
        self.lengths: list[torch.Tensor] = []
        self.losses: dict[str, list[torch.Tensor]] = {}
        self.frames, self.collect_s, self.train_s = 0, 0.0, 0.0

    def episodes(self, returns: torch.Tensor, lengths: torch.Tensor) -> None:
        self.returns.append(returns.float())
        self.lengths.append(lengths.float())

    def loss(self, name: str, value: torch.Tensor) -> None:
        self.losses.setdefault(name, []).append(value.detach())

    def timing(self, frames: int, collect_s: float, train_s: float) -> None:
        self.frames += frames
        self.collect_s += collect_s
        self.train_s += train_s

    def log(self, logger: MetricsLogger, frames: int, eps: float | None) -> None:
        """Write the charts and losses gathered since the last call at ``frames`` (``eps``: the exploration
        rate, None where the learner has none), and start afresh."""
        overall = self.frames / max(self.collect_s + self.train_s, 1e-9)
        # learn: frames per second of the gradient steps (with the buffer writes) alone
        logger.sps(
            frames,
            overall,
            collect=self.frames / max(self.collect_s, 1e-9),
            learn=self.frames / max(self.train_s, 1e-9),
        )
        if eps is not None:
            logger.epsilon(frames, eps)
        if self.returns:
            returns, lengths = torch.cat(self.returns), torch.cat(self.lengths)
            if returns.numel():
                logger.episodes(frames, returns.mean().item(), lengths.mean().item())
        if self.losses:
            logger.losses(frames, **{name: torch.stack(v).mean().item() for name, v in self.losses.items()})
        self._clear()
