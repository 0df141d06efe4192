"""Strict JSON: what deepcov prints is RFC 8259 JSON (no NaN or Infinity), what it reads is bounded."""

from __future__ import annotations

import json
import math
from typing import Any


def dumps(obj: Any) -> str:
    """JSON text of plain data with every non-finite float written as null."""
    return json.dumps(finite(obj), allow_nan=False)


def finite(obj: Any) -> Any:
    """A copy of plain data with NaN and ±Infinity replaced by None."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    return obj


def runs_json(header: dict, runs: dict[str, list]) -> str:
    """JSON text of ``header``'s fields and ``"runs": runs``, every row of every run on a line of its own (a short,
    diffable file: the benchmarks' per-case records)."""
    lines = [json.dumps(header)[:-1] + ', "runs": {']
    for j, (key, rows) in enumerate(runs.items()):
        lines.append(f" {json.dumps(key)}: [")
        lines += ["  " + json.dumps(r) + ("," if i < len(rows) - 1 else "") for i, r in enumerate(rows)]
        lines.append(" ]" + ("," if j < len(runs) - 1 else ""))
    return "\n".join([*lines, "}}"]) + "\n"


def loads(text: str) -> Any:
    """Parse JSON text; ValueError (one line) for invalid text, non-finite numbers or nesting too deep."""

    def refuse(token: str):
        raise ValueError(f"{token} is not a JSON number")

    try:
        return json.loads(text, parse_constant=refuse)
    except RecursionError:
        raise ValueError("nested too deeply") from None
    except json.JSONDecodeError as err:
        raise ValueError(str(err).splitlines()[0]) from None


def read_file(path, what: str = "file") -> Any:
    """The JSON in ``path``; ValueError in one line when it is missing or not JSON (``what`` names it)."""
    from pathlib import Path

    try:
        return loads(Path(path).read_text())
    except FileNotFoundError:
        raise ValueError(f"{what} {path} does not exist") from None
    except (UnicodeDecodeError, ValueError) as err:
        raise ValueError(f"{what} {path} is not valid JSON ({str(err).splitlines()[0]})") from None
