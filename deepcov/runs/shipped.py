"""What ships with deepcov: the pretrained checkpoints, the live configs and the held-out cases, as package data.

- checkpoints: ``deepcov/checkpoints/<name>.pt``;
- configs: ``deepcov/configs/<name>.yaml`` (a link to the repository's top-level ``configs/`` folder, so
  a wheel, a plain ``pip install .`` and an editable install all carry the live configs);
- cases: ``deepcov/cases/<name>.json`` (``heldout``: the 256 held-out bell cases of the DQN tables;
  ``families/<family>``: 100 held-out cases of each shape family; ``bell_8_8_2``: every start of the
  paper's object; ``objects/step``: a points object; ``team_heldout2``: the held-out bells with two start cells
  each, docs/team.md §6).

Each can be named instead of given as a path: ``resolve_checkpoint("dqn")`` (``deepcov evaluate
--checkpoint dqn``, ``deepcov.load_policy("dqn")``), ``resolve_config("paper_single")`` (``deepcov train
paper_single``), ``resolve_cases("heldout")`` (``--cases heldout``). A path that exists is always used as
given; the older spelling ``checkpoints/dqn.pt`` (the folder before the package carried it) still names
the shipped file.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

CHECKPOINT_DIR = Path(str(resources.files("deepcov") / "checkpoints"))
CONFIG_DIR = Path(str(resources.files("deepcov") / "configs"))
CASES_DIR = Path(str(resources.files("deepcov") / "cases"))


def checkpoint_names() -> list[str]:
    """The names of the shipped checkpoints (``dqn``, ``tabular_single``, ...)."""
    return sorted(p.stem for p in CHECKPOINT_DIR.glob("*.pt"))


def config_names() -> list[str]:
    """The names of the shipped (live) configs (``paper_single``, ``dqn_fast_expert``, ...)."""
    return sorted(p.stem for p in CONFIG_DIR.glob("*.yaml"))


def case_names() -> list[str]:
    """The names of the shipped cases files (``heldout``, ``families/star``, ...)."""
    return sorted(str(p.relative_to(CASES_DIR).with_suffix("")) for p in CASES_DIR.rglob("*.json"))


def checkpoint(name: str) -> Path:
    """The file of shipped checkpoint ``name``."""
    return CHECKPOINT_DIR / f"{name}.pt"


def _named(path: str | Path, folder: Path, suffix: str, legacy: str) -> Path:
    path = Path(path)
    if path.exists() or path.is_absolute():
        return path
    if path.suffix == "" and (folder / f"{path}{suffix}").is_file():
        return folder / f"{path}{suffix}"  # a name: "dqn", "families/star"
    if path.parts[:1] == (legacy,) and len(path.parts) == 2 and (folder / path.name).is_file():
        return folder / path.name  # "checkpoints/dqn.pt" from any directory
    return path


def resolve_checkpoint(path: str | Path) -> Path:
    """``path`` itself when it exists (or is absolute); else the shipped checkpoint it names, if any."""
    return _named(path, CHECKPOINT_DIR, ".pt", "checkpoints")


def resolve_cases(path: str | Path) -> Path:
    """``path`` itself when it exists (or is absolute); else the shipped cases file it names, if any."""
    return _named(path, CASES_DIR, ".json", "cases")


def resolve_config(path: str | Path) -> Path:
    """``path`` itself when it exists (or is absolute); else the shipped config it names, if any."""
    return _named(path, CONFIG_DIR, ".yaml", "configs")
