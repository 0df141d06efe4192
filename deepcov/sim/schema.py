"""The schema of the files that describe objects: cases files and points files, checked before any work starts.

One pydantic model per kind of case, told apart by its keys (``CASE_KINDS``: ``"a"`` a bell, ``"points"`` a point
object; a further kind, a mesh, is one more model and one more entry there). These are the rules that need no world;
``deepcov.sim.cases.check_cases`` then checks every object against the world (inside the workspace, on or above the
ground, a simple polygon with an area, exactly the world's number of points, a free start cell that can cover them).

**Points** (``Points``): a list of at least 3 and at most ``MAX_POINTS`` distinct, finite ``[x, y]`` pairs, metres.
The object is the closed polygon p_0 -> p_1 -> ... -> p_(P-1) -> p_0, whose last segment is the base chord on the
ground. Either orientation is accepted: the world uses the polygon's segments and its convex hull, which do not
depend on it (a test checks that a reversed object gives the same visibility). The shape families and the bell run
clockwise: from the left end on the ground, over the top, to the right end.

Errors are one line: ``case 3: points.1.1: Input should be a valid number``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

from pydantic import AfterValidator, BeforeValidator, Discriminator, Field, Tag, TypeAdapter, ValidationError

from deepcov.util.limits import check_file_size
from deepcov.util.settings import Strict, as_tuple

MAX_POINTS = 4096  # vertices of one object: far above any world's n_points (at most 31), far below a memory problem


def _distinct(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    seen: dict[tuple[float, float], int] = {}
    for k, p in enumerate(points):
        if p in seen:
            raise ValueError(f"points {seen[p]} and {k} coincide")
        seen[p] = k
    return points


Point = Annotated[tuple[float, float], BeforeValidator(as_tuple)]
Points = Annotated[list[Point], Field(min_length=3, max_length=MAX_POINTS), AfterValidator(_distinct)]
StartCell = int  # its range is the world's (check_cases)


class BellCase(Strict):
    """A bell a exp(-(x - b)^2 / 2c^2) (world.md §2) and a start cell."""

    a: float
    b: float
    c: float
    start_cell: StartCell


class PointsCase(Strict):
    """An object given by its boundary points (``Points``) and a start cell."""

    points: Points
    start_cell: StartCell


class PointsFile(Strict):
    """A points file: ``{"points": [[x, y], ...]}``."""

    points: Points


# A case's kind by the key that only it has; a mesh case would be one more entry.
CASE_KINDS: dict[str, tuple[str, type[Strict]]] = {"a": ("bell", BellCase), "points": ("points", PointsCase)}


def _kind(case: Any) -> str | None:
    if isinstance(case, dict):
        for key, (kind, _) in CASE_KINDS.items():
            if key in case:
                return kind
    return None


_CASE = Annotated[
    Annotated[BellCase, Tag("bell")] | Annotated[PointsCase, Tag("points")],
    Discriminator(
        _kind,
        custom_error_type="case_kind",
        custom_error_message="must be an object with a, b, c, start_cell or points, start_cell",
    ),
]
CASES = TypeAdapter(Annotated[list[_CASE], Field(min_length=1)])


def error_line(err: ValidationError, kinds: bool = False) -> str:
    """The first error of ``err`` as ``where: what``; with ``kinds``, a list of cases: ``case i: where: what``."""
    e = err.errors()[0]
    loc = list(e["loc"])
    msg = e["msg"].removeprefix("Value error, ")
    if kinds and loc:
        head, rest = f"case {loc[0]}", [p for p in loc[1:2] if p not in ("bell", "points")] + loc[2:]
        return f"{head}: {'.'.join(map(str, rest))}: {msg}" if rest else f"{head} {msg}"
    return f"{'.'.join(map(str, loc))}: {msg}" if loc else msg


def read_json(path: str | Path, what: str) -> Any:
    """The JSON of a file (NaN and Infinity read as numbers, for the schema to refuse by case); ValueError (one
    line) for a missing, oversized, unreadable or invalid file."""
    path = Path(path)
    check_file_size(path, f"reading {what}")
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{what} {path} does not exist") from None
    except RecursionError:
        raise ValueError(f"{what} {path} is not valid JSON (nested too deeply)") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"{what} {path} is not valid JSON ({str(err).splitlines()[0]})") from None


def parse_case_list(data: Any) -> list[BellCase | PointsCase]:
    """A cases file's JSON, validated: one kind of case, as many points in every case; ValueError (one line)."""
    if not isinstance(data, list) or not data:
        raise ValueError("must hold a non-empty JSON list of cases")
    try:
        cases = CASES.validate_python(data)
    except ValidationError as err:
        raise ValueError(error_line(err, kinds=True)) from None
    first = type(cases[0])
    for i, case in enumerate(cases):
        if type(case) is not first:
            raise ValueError(f"case {i} mixes points and (a, b, c) cases: use one kind per file")
        if first is PointsCase and len(case.points) != len(cases[0].points):
            raise ValueError(f"case {i}: {len(case.points)} points, case 0 has {len(cases[0].points)}")
    return cases


def parse_points(data: Any) -> list[list[float]]:
    """A points file's JSON, validated (``PointsFile``): the points as [[x, y], ...]; ValueError (one line)."""
    if not isinstance(data, dict) or set(data) != {"points"}:
        raise ValueError('must hold one JSON object {"points": [[x, y], ...]}')
    try:
        return [list(p) for p in PointsFile.model_validate(data).points]
    except ValidationError as err:
        raise ValueError(error_line(err)) from None
