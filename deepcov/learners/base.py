"""What every learner hands back to the run that trained it (the learner interface of ``registry``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class TrainResult:
    """What a learner's ``train`` reports: environment steps of the whole run, and the final
    validation of the weights its checkpoint keeps (``deepcov.eval.scoring.summarize``'s fields)."""

    steps: int
    validation: dict[str, Any]
