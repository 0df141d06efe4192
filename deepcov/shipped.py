"""Where the shipped checkpoints are, wherever a command runs.

The repository's ``checkpoints/`` folder sits beside the ``deepcov`` package (an editable install
or a checkout on ``PYTHONPATH``), so its location comes from this file, not from the current
directory. ``resolve`` lets ``--checkpoint checkpoints/dqn.pt`` name a shipped checkpoint from
any directory: a path that exists is used as given, a relative ``checkpoints/...`` path that does
not exist is looked up in the shipped folder.
"""

from __future__ import annotations

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
CHECKPOINT_DIR = REPO_ROOT / "checkpoints"
TABULAR_SINGLE = CHECKPOINT_DIR / "tabular_single.pt"
TABULAR_RANDOM = CHECKPOINT_DIR / "tabular_random.pt"
DQN = CHECKPOINT_DIR / "dqn.pt"


def resolve(path: str | Path) -> Path:
    """``path`` itself when it exists (or is absolute); else the shipped file it names, if any."""
    path = Path(path)
    if path.exists() or path.is_absolute():
        return path
    shipped = REPO_ROOT / path
    if path.parts[:1] == ("checkpoints",) and shipped.exists():
        return shipped
    return path
