"""Quality against search budget: the shipped DQNs with search at decision time (``deepcov.eval.search``).

For each checkpoint and each search spec, one episode per held-out case (every case of a chunk planned in one
batch), scored against the oracle as ``deepcov compare`` scores; beside it the search's time per case and per
decision (planning seconds / cases, / steps of the plans), the greedy policy's and the oracle's time per case
on the same cases. Writes a JSON file and a figure (ratio to the optimum against milliseconds per decision).

    python benchmarks/search_budget.py [--checkpoints dqn dqn_plain dqn_points] [--specs beam:1 beam:2 ...]
        [--families] [--limit N] [--threads 1] [--out docs/search_budget.json] [--figure docs/search_budget.png]

``--families``: ``dqn_objects`` on the held-out cases of every shape family (``deepcov/cases/families``) instead
of the bell checkpoints on ``heldout``. Threads: torch's intra-op threads (``--threads 2`` uses both cores; on a
machine shared with other jobs one thread per process was several times faster).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from deepcov.eval.scoring import run_episodes, summarize
from deepcov.eval.search import Search, q_function
from deepcov.experiments.heldout import HeldOut
from deepcov.learners import checkpoint_config, policy_for_checkpoint
from deepcov.runs import shipped
from deepcov.runs.checkpoints import load_checkpoint
from deepcov.sim.objects import FAMILIES
from deepcov.sim.oracle import case_optimal_steps

SPECS = ["beam:1", "sample:8", "sample:32", "beam:2", "beam:4", "beam:8", "beam:8,depth:2", "beam:8,mirror", "beam:16"]


def measure(checkpoint: str, cases_name: str, specs: list[str], limit: int | None) -> dict:
    data = load_checkpoint(shipped.resolve_checkpoint(checkpoint))
    heldout = HeldOut.read(shipped.resolve_cases(cases_name), limit=limit)
    config = checkpoint_config(data).world
    world = heldout.world(config)
    t0 = time.perf_counter()
    cases, optimum = heldout.solved(config)
    # The oracle's time per case, alone (``solved`` also checks the cases).
    t0 = time.perf_counter()
    case_optimal_steps(world, cases.objects, cases.start_cells)
    oracle_s = (time.perf_counter() - t0) / len(cases)
    policy = policy_for_checkpoint(data, world)
    rows = []
    t0 = time.perf_counter()
    with torch.no_grad():
        episodes = run_episodes(world, policy, cases)
    greedy_s = (time.perf_counter() - t0) / len(cases)
    decisions = sum(e["steps"] for e in episodes)
    rows.append(
        {
            "search": "greedy",
            **summarize(episodes, optimum.tolist()),
            "ms_per_case": 1e3 * greedy_s,
            "ms_per_decision": 1e3 * greedy_s * len(cases) / decisions,
        }
    )
    for spec in specs:
        search = Search(q_function(policy), spec)
        with torch.no_grad():
            episodes = run_episodes(world, search, cases)
        t = search.timing
        rows.append(
            {
                "search": spec,
                **summarize(episodes, optimum.tolist()),
                "ms_per_case": 1e3 * t["seconds"] / t["cases"],
                "ms_per_decision": 1e3 * t["seconds"] / t["decisions"],
            }
        )
        print(checkpoint, cases_name, json.dumps(rows[-1]), flush=True)
    return {
        "checkpoint": checkpoint,
        "cases": cases_name,
        "n": len(cases),
        "oracle_ms_per_case": 1e3 * oracle_s,
        "rows": rows,
    }


def figure(results: list[dict], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for res in results:
        rows = [
            r
            for r in res["rows"]
            if r["search"] == "greedy" or r["search"].startswith("beam:") and "," not in r["search"]
        ]
        rows.sort(key=lambda r: r["ms_per_decision"])
        label = res["checkpoint"] if res["cases"] == "heldout" else f"{res['checkpoint']} ({res['cases']})"
        line = ax.plot([r["ms_per_decision"] for r in rows], [r["ratio_to_optimal"] for r in rows], "o-", label=label)
        for r in res["rows"]:
            if r["search"] not in [q["search"] for q in rows]:
                ax.plot(r["ms_per_decision"], r["ratio_to_optimal"], "x", color=line[0].get_color())
        for r in rows:
            ax.annotate(r["search"], (r["ms_per_decision"], r["ratio_to_optimal"]), fontsize=6, alpha=0.7)
    ax.set_xscale("log")
    ax.axhline(1.0, color="k", lw=0.5)
    ax.set_xlabel("search time per decision (ms; cases batched)")
    ax.set_ylabel("steps / the oracle's fewest (successful episodes)")
    ax.set_title("Quality against search budget (o: greedy, beam:W; x: sampling, depth, mirror)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def table(results: list[dict]) -> str:
    """The results as a markdown table."""

    def num(v, spec):
        return "-" if v is None else format(v, spec)

    lines = [
        "| checkpoint | cases | search | success | ratio to optimal | collisions | ms per case | ms per decision "
        "| oracle ms per case |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for res in results:
        for r in res["rows"]:
            lines.append(
                f"| {res['checkpoint']} | {res['cases']} ({res['n']}) | {r['search']} "
                f"| {num(r['success_rate'], '.3f')} "
                f"| {num(r['ratio_to_optimal'], '.4f')} | {num(r['collisions'], '.3f')} | {r['ms_per_case']:.1f} "
                f"| {r['ms_per_decision']:.2f} | {res['oracle_ms_per_case']:.1f} |"
            )
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--checkpoints", nargs="+", default=["dqn", "dqn_plain", "dqn_points"])
    p.add_argument("--specs", nargs="+", default=SPECS)
    p.add_argument("--families", action="store_true", help="dqn_objects on every family's held-out cases")
    p.add_argument("--limit", type=int, help="only the first N cases")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", default="docs/search_budget.json")
    p.add_argument("--figure", default="docs/search_budget.png")
    p.add_argument("--append", action="store_true", help="add to the results already in --out (the figure shows all)")
    p.add_argument("--table", action="store_true", help="only print --out's results as a markdown table")
    args = p.parse_args()
    if args.table:
        print(table(json.loads(Path(args.out).read_text())["results"]))
        return
    torch.set_num_threads(args.threads)
    if args.families:
        jobs = [("dqn_objects", f"families/{f}") for f in FAMILIES]
    else:
        jobs = [(c, "heldout") for c in args.checkpoints]
    before = json.loads(Path(args.out).read_text())["results"] if args.append and Path(args.out).is_file() else []
    meta = {"threads": args.threads, "batch": "every case of the file in one batch (up to 4096)"}
    results = list(before)
    for c, cases in jobs:
        results.append(measure(c, cases, args.specs, args.limit))
        Path(args.out).write_text(json.dumps({**meta, "results": results}, indent=1) + "\n")
    if args.figure:
        figure(results, args.figure)
    print(f"wrote {args.out}" + (f" and {args.figure}" if args.figure else ""))


if __name__ == "__main__":
    main()
