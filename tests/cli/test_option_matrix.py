"""No option silently ignored: every option of ``evaluate``, ``compare``, ``render`` and ``inspect``, crossed with
every world kind (``deepcov.worlds``), is either refused in one line naming it or read by that kind's command.

The matrix is generated from the parser itself and from the kinds' declarations, so a new option or a new kind
fails here until it is handled:

- refused: each option a kind does not declare (``WorldKind.honours``), given with a non-default value on that
  kind's tiny input, ends with exit 2 and one line that names the option;
- honoured: each option a kind declares is read by that kind's command (its code looks at ``args.<option>``)
  on the tiny inputs below, so a declaration cannot outlive the code that acted on it.

Render's figure modes (``--sensor``, ``--curves``, ``--families``, ``--families3d``) are not episodes of a world
and are handled by ``render`` itself (``tests/cli/test_analysis_cli.py``).
"""

from __future__ import annotations

import argparse
import json

import pytest
import trimesh
from cli_run import run_cli

from deepcov import worlds
from deepcov.cli.parser import build_parser
from deepcov.util.errors import UsageError

COMMANDS = ("evaluate", "compare", "render", "inspect")
FIGURE_MODES = {"sensor", "curves", "families", "families3d"}


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return {name: sub.choices[name] for name in COMMANDS}


PARSERS = _subparsers()


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """Tiny inputs of every kind: 2D, 3D, team and 3D team cases files, a points file and a mesh."""
    where = tmp_path_factory.mktemp("matrix")
    (where / "cases2d.json").write_text(json.dumps([{"a": 8, "b": 8, "c": 2, "start_cell": 0}]))
    (where / "team.json").write_text(json.dumps([{"a": 8, "b": 8, "c": 2, "start_cells": [0, 9]}]))
    small = json.loads(open(_shipped("world3d/small")).read())
    (where / "cases3d.json").write_text(json.dumps({"world": small["world"], "cases": small["cases"][:1]}))
    team3d = {"world": small["world"], "team": {"agents": 2, "seed": 0}, "cases": small["cases"][:1]}
    (where / "team3d.json").write_text(json.dumps(team3d))
    step = [[3, 0], [3, 4], [3, 8], [5, 8], [7, 8], [7, 6], [7, 4], [10, 4], [13, 4], [13, 2], [13, 0]]
    (where / "points.json").write_text(json.dumps({"points": step}))
    cube = trimesh.creation.box(extents=(1, 1, 1))
    cube.apply_translation([0, 0, 0.5])  # on the ground
    cube.export(where / "cube.stl")
    return where


def _shipped(name: str) -> str:
    from deepcov.runs import shipped

    return str(shipped.resolve_cases(name))


# The tiny runs of each (kind, command): together they take every branch that reads a declared option.
BASES = {
    ("2d", "evaluate"): [
        ["--checkpoint", "dqn_plain", "--cases", "{cases2d}"],
        ["--checkpoint", "dqn_plain", "--shape", "8", "8", "2", "--start-cell", "0"],
        ["--checkpoint", "dqn_plain", "--points", "{points}", "--all-starts", "--uncoverable", "score"],
    ],
    ("2d", "compare"): [
        ["--cases", "{cases2d}", "--tabular", "tabular_single", "--dqn", "dqn_plain"],
        ["--shapes", "1", "--tabular", "tabular_single", "--dqn", "dqn_plain"],
    ],
    ("2d", "render"): [
        ["--greedy", "--a", "8", "--b", "8", "--c", "2", "--start-cell", "0", "--out", "{out}.png"],
        ["--checkpoint", "dqn_plain", "--points", "{points}", "--start-cell", "0", "--out", "{out}.png"],
    ],
    ("2d", "inspect"): [
        ["--a", "8", "--b", "8", "--c", "2"],
        ["--points", "{points}", "--out", "{out}.png", "--cell", "54", "--camera", "2", "--kinematics", "continuous"],
    ],
    ("3d", "evaluate"): [["--policy", "greedy", "--cases", "{cases3d}"]],
    ("3d", "compare"): [["--cases", "{cases3d}"]],
    ("3d", "render"): [["--policy", "random", "--cases", "{cases3d}", "--out", "{out}.png"]],
    ("3d", "inspect"): [["--mesh", "{cube}", "--points", "32", "--pose", "-2", "0", "0.5", "0", "0", "0"]],
    ("team3d", "evaluate"): [["--policy", "greedy", "--cases", "{team3d}"]],
    ("team3d", "compare"): [["--cases", "{team3d}"]],
    ("team3d", "render"): [["--policy", "greedy", "--cases", "{team3d}", "--out", "{out}.png"]],
    ("team", "evaluate"): [["--policy", "greedy", "--cases", "{team}"]],
    ("team", "compare"): [["--cases", "{team}"]],
    ("team", "render"): [
        ["--greedy", "--a", "8", "--b", "8", "--c", "2", "--start-cells", "0", "9", "--out", "{out}.png"]
    ],
}
PAIRS = sorted({(kind.name, command) for kind in worlds.kinds() for command in kind.commands})


def test_every_kind_and_command_has_a_tiny_run():
    assert set(BASES) == set(PAIRS)


def _argv(command: str, base: list[str], inputs, tmp_path) -> list[str]:
    files = {p.stem: str(p) for p in inputs.iterdir()} | {"out": str(tmp_path / "out")}
    return [command, *(a.format(**files) for a in base)]


def _value(action: argparse.Action) -> list[str]:
    """Command-line words giving ``action`` a value other than its default."""
    if action.nargs == 0:
        return []
    if action.choices:
        return [str(next(c for c in action.choices if c != action.default))]
    one = "beam:2" if action.dest == "search" else "3" if action.type in (int, float) else "x"
    count = action.nargs if isinstance(action.nargs, int) else 1
    return [one] * count


def _refusals():
    for kind_name, command in PAIRS:
        kind = worlds.kind_named(kind_name)
        honoured = kind.honours.get(command, frozenset())
        for action in PARSERS[command]._actions:
            if not action.option_strings or action.dest in {"help", *FIGURE_MODES} or action.dest in honoured:
                continue
            yield pytest.param(kind_name, command, action, id=f"{command}-{kind_name}-{action.dest}")


@pytest.mark.parametrize(("kind_name", "command", "action"), list(_refusals()))
def test_an_option_a_kind_does_not_act_on_is_refused_in_one_line(capsys, inputs, tmp_path, kind_name, command, action):
    base = BASES[(kind_name, command)][0]
    flags = {a for a in base if a.startswith("--")}
    option = max(action.option_strings, key=len)
    if option in flags:
        pytest.skip(f"{option} is part of the tiny run")
    argv = [*_argv(command, base, inputs, tmp_path), option, *_value(action)]
    try:
        parsed = build_parser().parse_args(argv)
    except UsageError:  # argparse's own refusal (exclusive options): checked below like any other
        parsed = None
    taker = parsed and next(k for k in worlds.kinds() if command in k.commands and k.recognises(parsed))
    if taker and taker.name != kind_name:
        pytest.skip(f"{option} selects {taker.title}")  # a kind's own selector: refused there if it clashes
    code, out, err = run_cli(capsys, argv)
    err = err.strip()
    assert code == 2, (out, err)
    assert err.startswith("deepcov: error:") and "\n" not in err, err
    assert any(o in err for o in action.option_strings), err


class _Reads(argparse.Namespace):
    """A namespace that records which options its reader looked at."""

    def __getattribute__(self, name):
        if not name.startswith("_"):
            object.__getattribute__(self, "_read").add(name)
        return object.__getattribute__(self, name)


@pytest.mark.slow
@pytest.mark.parametrize(("kind_name", "command"), PAIRS, ids=[f"{c}-{k}" for k, c in PAIRS])
def test_every_option_a_kind_declares_is_read_by_its_command(capsys, monkeypatch, inputs, tmp_path, kind_name, command):
    kind = worlds.kind_named(kind_name)
    read: set[str] = set()
    original = kind.commands[command]

    def tracked(args):
        spy = _Reads(**vars(args))
        object.__setattr__(spy, "_read", read)
        return original(spy)

    monkeypatch.setattr(worlds, "run", lambda args, cmd: tracked(args) if cmd == command else None)
    for base in BASES[(kind_name, command)]:
        code, _, err = run_cli(capsys, _argv(command, base, inputs, tmp_path))
        assert code == 0, err
    unread = kind.honours[command] - read
    assert not unread, f"{kind.title} declares {sorted(unread)} for {command} but never reads them"
