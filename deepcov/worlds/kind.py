"""``WorldKind``: what a world declares to the commands (``deepcov.worlds``)."""

from __future__ import annotations

import argparse
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field


@dataclass(frozen=True)
class WorldKind:
    """One kind of world as the commands see it.

    name: its short name ("2d", "3d", "team"); title: how an error names its input ("3D cases");
    recognises: ``(args) -> bool``, whether a command's input is of this kind (a cases file's content, an
    option such as ``--mesh`` or ``--start-cells``); commands: command name -> ``run(args) -> int``;
    honours: command name -> the options (argparse dests) of that command this kind acts on; hints: option dest
    -> where that option does apply, added to the one-line refusal.
    """

    name: str
    title: str
    recognises: Callable[[argparse.Namespace], bool]
    commands: Mapping[str, Callable[[argparse.Namespace], int]]
    honours: Mapping[str, frozenset[str]] = field(default_factory=dict)
    hints: Mapping[str, str] = field(default_factory=dict)
