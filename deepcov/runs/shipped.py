"""What ships with deepcov: the pretrained checkpoints and the live configs, as package data.

The checkpoints are ``deepcov/checkpoints/<name>.pt`` and the configs ``configs/<name>.yaml``
(the package ``deepcov.configs``, mapped onto the repository's top-level ``configs/`` folder by
``pyproject.toml``), so a wheel, a plain ``pip install .`` and an editable install all carry them.

A shipped checkpoint or config can be named instead of given as a path: ``resolve_checkpoint("dqn")``
(``deepcov evaluate --checkpoint dqn``, ``deepcov.load_policy("dqn")``) and ``resolve_config("paper_single")``
(``deepcov train paper_single``). A path that exists is always used as given; the older spelling
``checkpoints/dqn.pt`` (the folder before the package carried it) still names the shipped file.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

CHECKPOINT_DIR = Path(str(resources.files("deepcov") / "checkpoints"))
CONFIG_DIR = Path(str(resources.files("deepcov") / "configs"))


def checkpoint_names() -> list[str]:
    """The names of the shipped checkpoints (``dqn``, ``tabular_single``, ...)."""
    return sorted(p.stem for p in CHECKPOINT_DIR.glob("*.pt"))


def config_names() -> list[str]:
    """The names of the shipped (live) configs (``paper_single``, ``dqn_fast_expert``, ...)."""
    return sorted(p.stem for p in CONFIG_DIR.glob("*.yaml"))


def checkpoint(name: str) -> Path:
    """The file of shipped checkpoint ``name``."""
    return CHECKPOINT_DIR / f"{name}.pt"


def _named(path: str | Path, folder: Path, suffix: str, legacy: str) -> Path:
    path = Path(path)
    if path.exists() or path.is_absolute():
        return path
    if len(path.parts) == 1 and path.suffix == "" and (folder / f"{path.name}{suffix}").is_file():
        return folder / f"{path.name}{suffix}"  # a bare name: "dqn"
    if path.parts[:1] == (legacy,) and len(path.parts) == 2 and (folder / path.name).is_file():
        return folder / path.name  # "checkpoints/dqn.pt" from any directory
    return path


def resolve_checkpoint(path: str | Path) -> Path:
    """``path`` itself when it exists (or is absolute); else the shipped checkpoint it names, if any."""
    return _named(path, CHECKPOINT_DIR, ".pt", "checkpoints")


def resolve_config(path: str | Path) -> Path:
    """``path`` itself when it exists (or is absolute); else the shipped config it names, if any."""
    return _named(path, CONFIG_DIR, ".yaml", "configs")
