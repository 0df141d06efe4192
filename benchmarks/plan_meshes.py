"""``deepcov plan`` on real meshes from other packages: per mesh its triangles, shells and what was dropped, and
per planner its steps, coverage, path length and seconds (docs/plan.md).

    python benchmarks/plan_meshes.py MESH[@y] [MESH[@y] ...] [--policies greedy cover-then-tour dqn3d dqn3d:beam:4]
        [--points 128] [--out docs/plan_meshes.json]

Each mesh is planned with ``--fit`` (their units differ and most do not stand in a 5 m workspace as given),
z up, or y up when given as ``FILE@y``; ``dqn3d:SPEC`` is the shipped 3D DQN with ``--search SPEC``. Prints a
markdown table and writes the JSON.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def policy_args(name: str) -> list[str]:
    if name in ("greedy", "cover-then-tour"):
        return ["--policy", name]
    checkpoint, _, spec = name.partition(":")
    return ["--checkpoint", checkpoint, *(["--search", spec] if spec else [])]


def plan(mesh: str, policy: str, args) -> dict:
    path, _, up = mesh.partition("@")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "plan.json"
        argv = ["plan", "--mesh", path, "--fit", "--up", up or "z", "--points", str(args.points)]
        argv += [*policy_args(policy), "--out", str(out)]
        runner = "import sys; from deepcov.cli import main; sys.exit(main())"
        done = subprocess.run([sys.executable, "-c", runner, *argv], capture_output=True, text=True)
        if done.returncode != 0:
            return {"error": done.stderr.strip().splitlines()[-1]}
        p = json.loads(out.read_text())
    return {
        "steps": len(p["steps"]),
        "coverage": p["coverage"],
        "unseeable": len(p["unseeable"]),
        "success": p["success"],
        "path_length": p["path_length"],
        "seconds": p["seconds"],
        "table_seconds": p["table_seconds"],
        "tracer": p["tracer"],
        "up": p["up"],
        "mesh": p["mesh"],
    }


def table(results: dict, policies: list[str]) -> str:
    head = "| mesh (up) | triangles | shells | closed | dropped (degenerate, repeated) | table s | "
    head += " | ".join(f"{p}: steps, s" for p in policies) + " | coverage (no pose sees) |"
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for mesh, rows in results.items():
        first = next((r for r in rows.values() if "mesh" in r), None)
        if first is None:
            lines.append(f"| {Path(mesh.partition('@')[0]).name} | {next(iter(rows.values()))['error']} |")
            continue
        m = first["mesh"]
        cells = [
            f"{Path(mesh.partition('@')[0]).name} ({first['up']})",
            str(m["triangles"]),
            str(m["shells"]),
            "yes" if m["closed"] else "no",
            f"{m['degenerate_dropped']}, {m['duplicates_dropped']}",
            f"{first['table_seconds']:.1f}",
        ]
        for p in policies:
            r = rows[p]
            mark = "" if r.get("success") else " (not all)"
            cells.append("-" if "error" in r else f"{r['steps']}{mark}, {r['seconds']:.2f}")
        cells.append(f"{first['coverage']:.3f} ({first['unseeable']})")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("meshes", nargs="+")
    p.add_argument("--policies", nargs="+", default=["greedy", "cover-then-tour", "dqn3d", "dqn3d:beam:4"])
    p.add_argument("--points", type=int, default=128)
    p.add_argument("--out", default=str(ROOT / "docs" / "plan_meshes.json"))
    args = p.parse_args()
    results = {}
    for mesh in args.meshes:
        results[mesh] = {policy: plan(mesh, policy, args) for policy in args.policies}
        print(
            mesh,
            json.dumps({k: {x: v.get(x) for x in ("steps", "seconds", "error")} for k, v in results[mesh].items()}),
            flush=True,
        )
    Path(args.out).write_text(json.dumps({"points": args.points, "results": results}, indent=1) + "\n")
    print(table(results, args.policies))


if __name__ == "__main__":
    main()
