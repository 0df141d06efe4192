"""Check that a refactor left behaviour unchanged: run the same ``deepcov ... --json`` commands on an
older checkout and on this one, and compare the outputs with every timing field left out.

    git worktree add --detach /tmp/before <commit>
    python benchmarks/before_after.py --before /tmp/before [--only NAME,...] [--list]

Each command runs in a fresh process, once with ``PYTHONPATH`` set to the older checkout and once to this
repository, with the same interpreter (so the same torch). Timing fields (any key containing ``time``,
``seconds``, ``_s`` at the end, ``ms`` or ``per_second``) differ between any two runs and are dropped;
every other number must match exactly. Prints one line per command and exits 1 on any difference.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# name -> arguments of `deepcov`; each prints one JSON object.
COMMANDS: dict[str, list[str]] = {
    "dqn-heldout": ["evaluate", "--checkpoint", "dqn", "--cases", "heldout", "--json"],
    "dqn-heldout-beam4": ["evaluate", "--checkpoint", "dqn", "--cases", "heldout", "--search", "beam:4", "--json"],
    "tabular-random": ["evaluate", "--checkpoint", "tabular_random", "--cases", "heldout", "--json"],
    "compare-bell": ["compare", "--cases", "bell_8_8_2", "--json"],
    "compare3d-small": ["compare", "--cases", "world3d/small", "--json"],
    "team2": ["evaluate", "--checkpoint", "team2", "--cases", "team_heldout2", "--json"],
    "dqn3d-heldout": ["evaluate", "--checkpoint", "dqn3d", "--cases", "world3d/heldout", "--json"],
    "greedy3d-small": ["evaluate", "--policy", "greedy", "--cases", "world3d/small", "--json"],
}

_RUNNER = "import sys; from deepcov.cli import main; sys.exit(main())"


def _is_timing(key: str) -> bool:
    key = key.lower()
    return any(part in key for part in ("time", "seconds", "ms", "per_second")) or key.endswith("_s")


def without_timings(value):
    if isinstance(value, dict):
        return {k: without_timings(v) for k, v in value.items() if not _is_timing(k)}
    if isinstance(value, list):
        return [without_timings(v) for v in value]
    return value


def run(checkout: Path, args: list[str]) -> dict:
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    done = subprocess.run([sys.executable, "-c", _RUNNER, *args], env=env, cwd=checkout, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{checkout}: deepcov {' '.join(args)} failed: {done.stderr.strip().splitlines()[-1:]}")
    return json.loads(done.stdout)


def first_difference(a, b, path: str = "") -> str | None:
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b)):
            if key not in a or key not in b:
                return f"{path}.{key}: only in {'after' if key in b else 'before'}"
            found = first_difference(a[key], b[key], f"{path}.{key}")
            if found:
                return found
        return None
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{path}: {len(a)} items before, {len(b)} after"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            found = first_difference(x, y, f"{path}[{i}]")
            if found:
                return found
        return None
    return None if a == b else f"{path}: {a!r} before, {b!r} after"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", type=Path, required=True, help="an older checkout of the repository")
    parser.add_argument("--only", default=",".join(COMMANDS), help="comma-separated names (see --list)")
    parser.add_argument("--list", action="store_true", help="print the commands and exit")
    args = parser.parse_args()
    if args.list:
        for name, command in COMMANDS.items():
            print(f"{name:20s} deepcov {' '.join(command)}")
        return 0
    names = [n for n in args.only.split(",") if n]
    unknown = sorted(set(names) - set(COMMANDS))
    if unknown:
        parser.error(f"unknown command name(s) {unknown}; --list shows them")
    differ = 0
    for name in names:
        before = without_timings(run(args.before.resolve(), COMMANDS[name]))
        after = without_timings(run(REPO, COMMANDS[name]))
        found = first_difference(before, after)
        differ += found is not None
        print(f"{name:20s} {'identical' if found is None else 'DIFFERS at ' + found}", flush=True)
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
