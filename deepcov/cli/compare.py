"""``deepcov compare (--cases FILE | --shapes N [--seed S]) [--json] [--tabular PATH ...] [--dqn PATH ...]``
and ``deepcov compare (--cases FILE | --shapes N [--seed S]) --sweep DIR [--json]``.

Runs the tabular reference, the DQN, the greedy heuristic, the random policy and the oracle
on the same cases (``deepcov.experiments.compare``, where every row field is defined). The learned
policies come from the shipped checkpoints ``tabular_random`` and ``dqn``
(found from any directory, ``deepcov.runs.shipped``) unless ``--tabular`` / ``--dqn`` name others
(several: one row each). A default checkpoint that does not exist is skipped with a warning on
stderr; a checkpoint named on the command line that does not exist is an error (one line, exit 2).
With ``--json`` the output is exactly one JSON object ``{"rows": [{"learner", "checkpoint",
"success_rate", "mean_steps", "ratio_to_optimal", "collisions"}, ...]}`` (``null`` for a mean over
no successful episode; ``checkpoint`` is null for the baselines; docs/metrics.md defines each field).
``--search SPEC [SPEC ...]`` adds a row per (checkpoint, search) after the checkpoint's greedy row
(``deepcov.eval.search``): every row then has ``search`` (null for greedy ones), the search rows
``ms_per_case`` and ``ms_per_decision`` (planning time, every case in one batch), the oracle's row its
``ms_per_case``.

``--sweep DIR``: every finished trial of a ``deepcov sweep`` directory on the cases, aggregated
per group (``deepcov.experiments.sweep.compare``): ``{"rows": [{"learner", "group", "n", "success_rate",
"success_rate_ci", "mean_ratio_to_optimal", "mean_ratio_to_optimal_ci", "collisions"}, ...],
"failed": [{"name", "error"}, ...]}``.

A 3D cases file compares 3D checkpoints (``--checkpoint``) with the planners and the bound
(``deepcov.worlds.space``); a team cases file (entries with ``"start_cells"``) team checkpoints (``--team PATH
...``), the greedy team and a random team beside the joint optimum (``deepcov.worlds.team``). The kind of the
input decides (``deepcov.worlds``); an option that kind does not act on is refused in one line.
"""

from __future__ import annotations

from deepcov.cli.options import add_scoring_options, add_search_option
from deepcov.util import seeding


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "compare",
        help="run every learner, the baselines and the oracle on the same cases",
        description="Compare the tabular reference, the DQN, the greedy heuristic, the random policy and the oracle "
        "on the same cases: success rate, mean steps of the successful episodes, mean ratio of their steps to the "
        "oracle's fewest steps on the same case, and collisions.",
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument(
        "--cases",
        help='cases file (a JSON list of {"a", "b", "c", "start_cell"} or {"points", "start_cell"}) or a shipped '
        "cases name (heldout, bell_8_8_2, families/star, ...)",
    )
    src.add_argument("--shapes", type=int, metavar="N", help="draw N random held-out cases instead (see --seed)")
    p.add_argument(
        "--seed",
        type=int,
        default=seeding.HELDOUT,
        help=f"seed of --shapes and of the random policy (default {seeding.HELDOUT})",
    )
    p.add_argument(
        "--tabular",
        nargs="+",
        metavar="PATH",
        help="tabular checkpoints: files or shipped names (default tabular_random)",
    )
    p.add_argument("--dqn", nargs="+", metavar="PATH", help="DQN checkpoints: files or shipped names (default dqn)")
    p.add_argument(
        "--team",
        nargs="+",
        metavar="PATH",
        help="with a team cases file (start_cells): team checkpoints (default team2)",
    )
    p.add_argument("--sweep", metavar="DIR", help="a deepcov sweep directory: its checkpoints aggregated per group")
    p.add_argument(
        "--checkpoint",
        nargs="+",
        metavar="CKPT",
        help="3D cases: learned 3D checkpoints (files or shipped names, e.g. dqn3d), one row each",
    )
    p.add_argument(
        "--exact", action="store_true", help="3D cases: add the exact optimum (small cases only, at most 20 targets)"
    )
    add_scoring_options(p)
    add_search_option(p, many=True)
    p.set_defaults(run=run, _parser=p)


def run(args) -> int:
    from deepcov import worlds

    return worlds.run(args, "compare")
