"""``deepcov evaluate --checkpoint PATH (--cases FILE | OBJECT (--all-starts | --start-cell N)) [--json]``.

OBJECT is ``--shape A B C`` or ``--points FILE`` (one object ``{"points": [[x, y], ...]}``).

Runs the checkpoint's greedy policy (any learner: the checkpoint names it) for one
episode per case, beside the oracle's fewest steps of the same case. With ``--json`` prints
exactly one JSON object: ``{"results": [{"steps", "success", "collisions", "covered",
"optimal_steps", "ratio_to_optimal"}, ...], "summary": {...}}``, the results in case order;
``optimal_steps`` is null where the points cannot all be covered from the start, and
``ratio_to_optimal`` (steps / optimal steps) is null unless the episode succeeded. The summary
is ``deepcov.eval.scoring.summarize``'s (success rate, mean steps of the successful episodes, their
mean ratio to the oracle's fewest steps, collisions per episode; docs/metrics.md) with
``mean_optimal_steps`` (over the cases with an optimum), ``learner`` and ``checkpoint``.

``--search SPEC`` plans with search at decision time over the checkpoint's Q-values (``deepcov.eval.search``,
for example ``beam:8``) instead of acting greedily; the summary then also holds ``search``, ``ms_per_case`` and
``ms_per_decision`` (planning time per case and per step of the plans, every case planned in one batch) and the
oracle's ``oracle_ms_per_case``.

A 3D cases file goes with ``--policy`` (a planner) or a 3D ``--checkpoint`` (``deepcov.worlds.space``); a team
cases file (entries with ``"start_cells": [k1, ..., kK]``) with ``--policy greedy`` (the greedy team) or a team
learner's ``--checkpoint``, beside the joint optimum (``deepcov.worlds.team``). The kind of the input decides
(``deepcov.worlds``); an option that kind does not act on is refused in one line.
"""

from __future__ import annotations

from deepcov.cli.options import add_scoring_options, add_search_option


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "evaluate",
        help="run a checkpoint's greedy policy on given cases",
        description="Run the greedy policy of a checkpoint (tabular or DQN) for one episode per case. A cases file "
        'is a JSON list of {"a": .., "b": .., "c": .., "start_cell": ..} or of {"points": [[x, y], ...], '
        '"start_cell": ..}.',
    )
    who = p.add_mutually_exclusive_group(required=True)
    who.add_argument("--checkpoint", help="checkpoint file, or a shipped checkpoint's name (e.g. tabular_single, dqn)")
    who.add_argument(
        "--policy",
        choices=["greedy", "cover-then-tour", "random"],
        help="with 3D cases: a classical planner; with a team cases file (start_cells): greedy, the greedy team",
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--cases", help="cases file, or a shipped cases name (heldout, bell_8_8_2, families/star, ...)")
    src.add_argument("--shape", nargs=3, type=float, metavar=("A", "B", "C"), help="one object (a, b, c)")
    src.add_argument("--points", metavar="FILE", help='one object given by its points: JSON {"points": [[x, y], ...]}')
    starts = p.add_mutually_exclusive_group()
    starts.add_argument("--all-starts", action="store_true", help="with --shape or --points: every free start cell")
    starts.add_argument("--start-cell", type=int, help="with --shape or --points: one start cell i + 10 j")
    add_scoring_options(p)
    add_search_option(p)
    p.set_defaults(run=run, _parser=p)


def run(args) -> int:
    from deepcov import worlds

    return worlds.run(args, "evaluate")
