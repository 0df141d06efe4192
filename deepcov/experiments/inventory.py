"""What ships with deepcov (``deepcov configs``): the live configs, the pretrained checkpoints, the cases files.

Each can be named instead of given as a path (``deepcov.runs.shipped``): ``deepcov train paper_single``,
``deepcov evaluate --checkpoint dqn``, ``--cases heldout``.

- configs: name, what it makes (its header comment's first line, ``# Makes: ...``) and what it is (the
  header's first other line, up to its colon);
- checkpoints: name, learner, file size, and how long it trained (a DQN's ``frames``, a tabular
  learner's ``episode``s); read with ``torch.load(weights_only=True, mmap=True)``, so listing them
  loads no weights;
- cases files: name, number of cases and kind of object (``bell``: (a, b, c); ``points``; ``mesh``: 3D).
"""

from __future__ import annotations

from pathlib import Path

import torch

from deepcov.runs import shipped
from deepcov.util import jsonio


def header(path: str | Path) -> list[str]:
    """The lines of a YAML file's header comment (the comment block it starts with), without ``#``."""
    lines = []
    for line in Path(path).read_text().splitlines():
        text = line.strip()
        if not text.startswith("#"):
            break
        lines.append(text.lstrip("#").strip())
    return lines


def describe_config(path: str | Path) -> dict:
    """``{"makes", "description"}`` of a config file from its header comment: ``makes``, its first line,
    ``Makes: ...`` (the shipped checkpoint it makes, and the command), without the label; ``description``,
    the first line that is not ``Makes:`` or ``Train:``, up to its first ``": "`` (the rest says how).
    None where the header has no such line."""
    lines = header(path)
    makes = next((line.removeprefix("Makes:").strip() for line in lines if line.startswith("Makes:")), None)
    about = next((line for line in lines if line and not line.startswith(("Makes:", "Train:"))), None)
    return {"makes": makes, "description": None if about is None else about.split(": ")[0].rstrip(",.")}


def configs() -> list[dict]:
    """``{"name", "makes", "description"}`` of every shipped config (``describe_config``)."""
    return [{"name": n, **describe_config(shipped.CONFIG_DIR / f"{n}.yaml")} for n in shipped.config_names()]


def checkpoints() -> list[dict]:
    """``{"name", "learner", "size_bytes", "frames", "episodes"}`` of every shipped checkpoint (None where
    the learner does not count it)."""
    out = []
    for name in shipped.checkpoint_names():
        path = shipped.checkpoint(name)
        data = torch.load(path, map_location="cpu", weights_only=True, mmap=True)
        out.append(
            {
                "name": name,
                "learner": data.get("learner"),
                "size_bytes": path.stat().st_size,
                "frames": data.get("frames"),
                "episodes": data.get("episode"),
            }
        )
    return out


def cases_files() -> list[dict]:
    """``{"name", "cases", "objects"}`` of every shipped cases file (objects: ``bell``, ``points`` or ``mesh``)."""
    from deepcov.sim3d.cases import is_3d

    out = []
    for name in shipped.case_names():
        data = jsonio.loads((shipped.CASES_DIR / f"{name}.json").read_text())
        if is_3d(data):  # 3D cases: a list, or {"world": ..., "cases": [...]}
            cases = data["cases"] if isinstance(data, dict) else data
            out.append({"name": name, "cases": len(cases), "objects": "mesh"})
            continue
        if not isinstance(data, list):  # an object file (``objects/step``: {"points": ...}), not cases
            continue
        kind = "points" if data and "points" in data[0] else "bell"
        out.append({"name": name, "cases": len(data), "objects": kind})
    return out


def inventory() -> dict:
    """``{"configs": configs(), "checkpoints": checkpoints(), "cases": cases_files()}``."""
    return {"configs": configs(), "checkpoints": checkpoints(), "cases": cases_files()}


def format_inventory(inv: dict) -> str:
    """The three lists as aligned text, one item a line."""
    lines = ["configs (deepcov train NAME):"]
    width = max((len(c["name"]) for c in inv["configs"]), default=0)
    for c in inv["configs"]:
        makes = f" -> {c['makes'].split()[0]}" if c["makes"] else ""  # the file; the command is in --json
        lines.append(f"  {c['name']:<{width}}  {c['description'] or ''}{makes}".rstrip())
    lines.append("checkpoints (--checkpoint NAME, --dqn NAME, --tabular NAME):")
    width = max((len(c["name"]) for c in inv["checkpoints"]), default=0)
    for c in inv["checkpoints"]:
        trained = (
            f"{c['frames']:,} frames"
            if c["frames"] is not None
            else f"{c['episodes']:,} episodes"
            if c["episodes"] is not None
            else ""
        )
        lines.append(f"  {c['name']:<{width}}  {c['learner']:<7}  {c['size_bytes'] / 1e6:5.1f} MB  {trained}".rstrip())
    lines.append("cases files (--cases NAME):")
    width = max((len(c["name"]) for c in inv["cases"]), default=0)
    lines += [f"  {c['name']:<{width}}  {c['cases']:4d} cases ({c['objects']})" for c in inv["cases"]]
    return "\n".join(lines)
