"""3D teams as the commands see them (team.md §8): ``evaluate`` and ``compare`` on a 3D team cases file
(``deepcov.sim3d.team_cases``: a 3D cases object with ``"team": {"agents": K, "seed": S}``).

- ``deepcov evaluate (--policy greedy | cover-then-tour | random | --checkpoint TEAM3D.pt [--search SPEC])
  --cases TEAM3D.json [--json]``: per-case ``results`` (``case``, ``start_cells``, ``steps``, ``success``,
  ``fraction_covered``, ``collisions``, ``seconds``, ``greedy_team_steps``) and a ``summary`` with
  ``ratio_to_greedy_team``; ``--policy greedy`` is the greedy team, ``cover-then-tour`` the team planner; a
  checkpoint is a team learner's trained with ``env.world: 3d`` and ``world.agents`` K.
- ``deepcov compare --cases TEAM3D.json [--team TEAM3D.pt ...] [--search SPEC ...] [--json]``: the team
  checkpoints (and each one's searches), the greedy team, team cover-then-tour, a random team and the team lower
  bound, one row each (``deepcov.experiments.compare_team3d``).
- ``deepcov render --cases TEAM3D.json [--case I] (--policy NAME | --checkpoint TEAM3D.pt [--search SPEC]) --out
  FILE.png``: one case's episode drawn, each camera's path in its own colour (``deepcov.figures.team3d_render``).
"""

from __future__ import annotations

from deepcov.util import jsonio
from deepcov.util.errors import UsageError
from deepcov.util.formatting import number
from deepcov.worlds.kind import WorldKind
from deepcov.worlds.searching import search_fields, searched, searched_entrants


def load(args):
    from deepcov.runs import shipped
    from deepcov.sim3d.team_cases import build_team_cases
    from deepcov.util.devices import resolve_device

    try:
        uncoverable = getattr(args, "uncoverable", "refuse")  # render has no --uncoverable
        return build_team_cases(shipped.resolve_cases(args.cases), uncoverable, resolve_device(args.device))
    except ValueError as err:
        raise UsageError(str(err)) from None


def team_checkpoint(name: str, bt, option: str = "--checkpoint"):
    """The greedy 3D team of checkpoint ``name`` (a file or a shipped name) for the cases ``bt``; UsageError (one
    line) for one that is not a 3D team learner's or plays another number of cameras."""
    from deepcov.learners import checkpoint_config, policy_for_checkpoint
    from deepcov.runs import shipped
    from deepcov.runs.checkpoints import CheckpointError, load_checkpoint

    try:
        data = load_checkpoint(shipped.resolve_checkpoint(name))
        if data.get("learner") != "team" or checkpoint_config(data).settings.env.world != "3d":
            raise CheckpointError("a 3D team needs a team learner's checkpoint trained with env.world: 3d")
        policy = policy_for_checkpoint(data, bt.team.world)
    except CheckpointError as err:
        raise UsageError(f"{option} {name}: {str(err).removeprefix('not a valid deepcov checkpoint: ')}") from None
    if policy.n_agents != bt.team.n_agents:
        raise UsageError(f"{option} {name}: a team of {policy.n_agents}, the cases give {bt.team.n_agents} cameras")
    return policy


def chosen_policy(args, bt):
    """(name, policy) of ``--policy`` or ``--checkpoint`` (exactly one is given), searched with ``--search``."""
    from deepcov.experiments.compare_team3d import team_policy

    if args.checkpoint is not None:
        name, policy = args.checkpoint, team_checkpoint(args.checkpoint, bt)
    else:
        name, policy = f"{args.policy} (team)", team_policy(args.policy)
    if args.search is not None:
        name, policy = f"{name} + search {args.search}", searched(policy, args.search, bt.team)
    return name, policy


def _one_policy(args) -> None:
    if (args.policy is None) == (args.checkpoint is None):
        raise UsageError("3D team cases: name --policy (greedy, cover-then-tour, random) or a 3D team --checkpoint")


def evaluate(args) -> int:
    from deepcov.experiments.compare_team3d import evaluate as run

    _one_policy(args)
    bt = load(args)
    name, policy = chosen_policy(args, bt)
    out = run(bt, policy)
    out["summary"].update(policy=name, agents=bt.team.n_agents, cases=str(args.cases))
    if args.search is not None:
        out["summary"].update(search_fields(policy))
    if args.json:
        print(jsonio.dumps(out))
        return 0
    for r in out["results"]:
        print(
            f"{r['case']:>28s} starts {r['start_cells']}: steps {r['steps']:3d}  success {str(r['success']):5s}  "
            f"covered {r['fraction_covered']:.3f}  greedy team {number(r['greedy_team_steps'], 'd')}"
        )
    s = out["summary"]
    print(
        f"{s['episodes']} episodes of {s['agents']} cameras ({name}): success rate {s['success_rate']:.3f}, mean "
        f"steps (successful) {number(s['mean_steps'])}, ratio to the greedy team "
        f"{number(s['ratio_to_greedy_team'], '.3f')}, {s['seconds_per_case']:.2f} s per case"
    )
    return 0


def compare(args) -> int:
    from deepcov.experiments.compare_team3d import compare as run

    bt = load(args)
    if args.search and not args.team:
        raise UsageError("compare --search: name the 3D team checkpoints to search with --team")
    learned = {name: team_checkpoint(name, bt, "--team") for name in args.team or ()}
    entrants = searched_entrants(learned, args.search, bt.team)
    rows = run(bt, entrants, seed=args.seed)
    if args.search:
        for row in rows:
            row.update(search_fields(entrants.get(row["policy"])))
    if args.json:
        print(jsonio.dumps({"rows": rows}))
        return 0
    print(f"{len(bt)} 3D cases of {bt.team.n_agents} cameras: cases file {args.cases}")
    print(
        f"{'policy':44s} {'success':>8s} {'steps':>7s} {'/greedy':>8s} {'/planner':>9s} {'/bound':>7s} {'s/case':>7s}"
    )
    for r in rows:
        print(
            f"{r['policy']:44s} {number(r['success_rate'], '.3f'):>8s} {number(r['mean_steps']):>7s} "
            f"{number(r['ratio_to_greedy_team'], '.3f'):>8s} {number(r['ratio_to_planner'], '.3f'):>9s} "
            f"{number(r['ratio_to_bound']):>7s} {number(r['seconds_per_case'], '.2f'):>7s}"
        )
    print(
        "steps: over each policy's successful episodes (the bound's: the mean lower bound); /greedy, /planner, /bound:"
        " mean over the cases both solved of steps / the greedy team's, the team planner's, the bound's"
    )
    return 0


def render(args) -> int:
    from deepcov.figures.render3d import save_figure
    from deepcov.figures.team3d_render import record_case, team_episode_figure

    _one_policy(args)
    if str(args.out).lower().endswith(".gif"):
        raise UsageError(f"--out {args.out}: a 3D team episode is drawn as a still image (.png, .svg, .pdf)")
    bt = load(args)
    i = args.case or 0
    if not 0 <= i < len(bt):
        raise UsageError(f"--case {i}: the cases file has {len(bt)} cases")
    name, policy = chosen_policy(args, bt)
    episode = record_case(bt, i, policy)
    title = f"{bt.team.n_agents} cameras, {name}, on {bt.built.names[i]}"
    save_figure(team_episode_figure(bt.team, episode, title=title), args.out, dpi=args.dpi)
    print(f"wrote {args.out}")
    return 0


def _recognises(args) -> bool:
    from deepcov.runs import shipped
    from deepcov.sim3d.team_cases import is_team3d_file

    if args.command not in ("evaluate", "compare", "render") or getattr(args, "cases", None) is None:
        return False
    try:
        return is_team3d_file(shipped.resolve_cases(args.cases))
    except ValueError:
        return False


_CASES = frozenset({"cases", "uncoverable", "json", "device"})
KIND = WorldKind(
    name="team3d",
    title="3D team cases",
    recognises=_recognises,
    commands={"evaluate": evaluate, "compare": compare, "render": render},
    honours={
        "evaluate": frozenset({"policy", "checkpoint", "search"}) | _CASES,
        "compare": frozenset({"team", "seed", "search"}) | _CASES,
        "render": frozenset({"policy", "checkpoint", "search", "case", "out", "dpi", "cases", "device"}),
    },
    hints={k: "name 3D team checkpoints with --team" for k in ("tabular", "dqn", "sweep", "checkpoint")},
)
