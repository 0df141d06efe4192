"""One metrics vocabulary for every learner, written by one logger into the run directory.

``MetricsLogger`` writes TensorBoard event files directly into the run directory. Every
scalar is logged against environment steps (all environments together, the x-axis every
learner shares; docs/metrics.md):

- ``charts/episodic_return``, ``charts/episodic_length``: mean undiscounted return and mean
  length (steps) of the training episodes that ended since the previous point;
- ``charts/SPS``: environment steps per second of training since the previous point (a
  learner may add the rate of a part of its work, e.g. the DQN's ``charts/collect_SPS`` and ``charts/learn_SPS``);
- ``charts/epsilon``: the exploration rate ε;
- ``losses/<name>``: the learner's losses, where it has them (the DQN's ``losses/td_loss``,
  ``losses/q_values``);
- ``validation/success_rate``, ``validation/mean_steps``, ``validation/ratio_to_optimal``,
  ``validation/collisions``: ``deepcov.eval.scoring.summarize`` of a greedy validation (a mean
  over no successful episode, None there, is logged as NaN: every validation has all four).

The hyper-parameters go to the text tab as a Markdown table when a run starts (CleanRL's
convention) and, with the final validation of the weights the checkpoint keeps (``final/*``),
to TensorBoard's HParams dashboard when it ends (``hparams``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from deepcov.runs.config import RunConfig

EPISODIC_RETURN = "charts/episodic_return"
EPISODIC_LENGTH = "charts/episodic_length"
SPS = "charts/SPS"
EPSILON = "charts/epsilon"
VALIDATION_KEYS = ("success_rate", "mean_steps", "ratio_to_optimal", "collisions")
VALIDATION = tuple(f"validation/{k}" for k in VALIDATION_KEYS)
FINAL = tuple(f"final/{k}" for k in VALIDATION_KEYS)


class MetricsLogger:
    """The TensorBoard writer of one run directory, speaking the vocabulary above.

    purge_step: on resume, the first environment step to write again; events the interrupted
    session logged at or after it are hidden, so curves do not double up.
    """

    def __init__(self, run_dir: str | Path, purge_step: int | None = None):
        from torch.utils.tensorboard import SummaryWriter

        self.writer = SummaryWriter(log_dir=str(run_dir), purge_step=purge_step)

    def episodes(self, step: int, mean_return: float, mean_length: float) -> None:
        self.writer.add_scalar(EPISODIC_RETURN, mean_return, step)
        self.writer.add_scalar(EPISODIC_LENGTH, mean_length, step)

    def sps(self, step: int, steps_per_second: float, **parts: float) -> None:
        """``charts/SPS`` and, for each named part of the work (e.g. ``collect``), ``charts/<part>_SPS``."""
        self.writer.add_scalar(SPS, steps_per_second, step)
        for name, value in parts.items():
            self.writer.add_scalar(f"charts/{name}_SPS", value, step)

    def epsilon(self, step: int, epsilon: float) -> None:
        self.writer.add_scalar(EPSILON, epsilon, step)

    def losses(self, step: int, **values: float) -> None:
        for name, value in values.items():
            self.writer.add_scalar(f"losses/{name}", value, step)

    def validation(self, step: int, summary: dict) -> None:
        """``summarize``'s success rate, mean steps, ratio to the optimum and collisions at ``step``."""
        for key, tag in zip(VALIDATION_KEYS, VALIDATION, strict=True):
            self.writer.add_scalar(tag, _number(summary.get(key)), step)

    def scalars(self, step: int, group: str, values: dict) -> None:
        """``group/<key>`` for every entry of ``values`` (None as NaN), e.g. the 3D DQN's validation."""
        for key, value in values.items():
            self.writer.add_scalar(f"{group}/{key}", _number(value), step)

    def figure(self, tag: str, figure, step: int) -> None:
        self.writer.add_figure(tag, figure, global_step=step)

    def text(self, tag: str, text: str) -> None:
        self.writer.add_text(tag, text)

    def hyperparameters(self, config: RunConfig) -> None:
        """The config as a Markdown table in the text tab, and the seed (written when a run starts)."""
        self.text("hyperparameters", hparams_markdown(config))
        self.text("seed", f"seed={config.seed}")

    def hparams(self, config: RunConfig, validation: dict, step: int) -> None:
        """Every setting and the final validation (``final/*`` scalars at ``step``) in the HParams dashboard."""
        from torch.utils.tensorboard.summary import hparams

        metrics = {tag: validation.get(key) for key, tag in zip(VALIDATION_KEYS, FINAL, strict=True)}
        experiment, start, end = hparams(flat_hparams(config), metrics)
        files = self.writer._get_file_writer()  # into this directory: add_hparams would open a sub-run
        for summary in (experiment, start, end):
            files.add_summary(summary)
        for tag, value in metrics.items():
            self.writer.add_scalar(tag, _number(value), step)

    def flush(self) -> None:
        self.writer.flush()

    def close(self) -> None:
        self.writer.close()

    def __enter__(self) -> MetricsLogger:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _number(value: float | None) -> float:
    return math.nan if value is None else float(value)


def _flatten(config: RunConfig) -> dict[str, Any]:
    flat: dict[str, Any] = {}

    def walk(prefix: str, node: Any) -> None:
        if isinstance(node, dict):
            for k, v in node.items():
                walk(f"{prefix}.{k}" if prefix else k, v)
        else:
            flat[prefix] = node

    walk("", config.model_dump(mode="json"))
    return flat


def flat_hparams(config: RunConfig) -> dict[str, bool | int | float | str]:
    """The config as dotted keys with HParams values (lists and null written as JSON text)."""
    return {k: v if isinstance(v, (bool, int, float, str)) else json.dumps(v) for k, v in _flatten(config).items()}


def hparams_markdown(config: RunConfig) -> str:
    """Hyper-parameters as a Markdown table for TensorBoard's text tab (CleanRL's convention)."""
    rows = "\n".join(f"|{k}|{v}|" for k, v in _flatten(config).items())
    return f"|param|value|\n|-|-|\n{rows}"
