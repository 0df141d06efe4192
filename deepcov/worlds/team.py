"""Teams of cameras as the commands see them (team.md): ``evaluate``, ``compare`` and ``render`` for several agents.

- ``deepcov evaluate (--policy greedy | --checkpoint TEAM.pt [--search SPEC]) --cases TEAM.json [--json]``: a
  team cases file (entries with ``"start_cells": [k1, ..., kK]``) scored with the greedy team baseline
  (``deepcov.sim.team.TeamGreedy``) or a team learner's checkpoint (``learner: team``, its ``world.agents`` the
  cases' K), each result beside ``optimal_steps``, the joint optimum (``deepcov.sim.team_oracle``).
- ``deepcov compare --cases TEAM.json [--team TEAM.pt ...] [--search SPEC ...] [--json]``: the team checkpoints
  (and each one's searches), the greedy team and a random team on the same cases, beside the joint optimum (one
  row each).
- ``deepcov render (--greedy | --checkpoint TEAM.pt [--search SPEC]) --a A --b B --c C --start-cells K1 K2 ... --out
  FILE.png|.gif``: the team's episode, each agent's trajectory and views in its own colour
  (``deepcov.sim.team_draw``).
"""

from __future__ import annotations

import json

from deepcov.util import jsonio
from deepcov.util.errors import UsageError
from deepcov.util.formatting import number
from deepcov.worlds.kind import WorldKind
from deepcov.worlds.searching import search_fields, searched


def is_team_cases(path: str | None) -> bool:
    """Whether ``path`` is a cases file whose first entry gives ``start_cells`` (a team cases file)."""
    if path is None:
        return False
    try:
        with open(path) as f:
            data = json.load(f)
    except (OSError, ValueError):
        return False
    return isinstance(data, list) and bool(data) and isinstance(data[0], dict) and "start_cells" in data[0]


def team_policy(path: str, agents: int | None = None, option: str = "--checkpoint", device="cpu"):
    """A team checkpoint's greedy team, its world (random objects) and its label; UsageError (one line) for a
    checkpoint that is not a team learner's or that does not play teams of ``agents`` (when given): its own
    ``world.agents``, or any size for a network reading its nearest teammates (``env.teammates: nearest``)."""
    from deepcov.eval.scoring import evaluation_world
    from deepcov.learners import checkpoint_config, policy_for_checkpoint
    from deepcov.runs import shipped
    from deepcov.runs.checkpoints import load_checkpoint

    data = load_checkpoint(shipped.resolve_checkpoint(path))
    if data.get("learner") != "team":
        raise UsageError(f"{option} {path}: a team of cameras needs a team learner's checkpoint (learner: team)")
    config = checkpoint_config(data)
    k = config.world.agents
    world = evaluation_world(config.world, device)
    policy = policy_for_checkpoint(data, world)
    if agents is not None and not policy.plays(agents):
        raise UsageError(f"{option} {path}: trained for {k} agents, the cases give {agents} start cells")
    size = "any size" if policy.plays(k + 1) else f"{k}"
    return policy, world, f"team of {size} ({config.settings.loss.mixer}, {path})"


def _read(args, world):
    from deepcov.runs import shipped
    from deepcov.sim.team import read_team_cases

    try:
        return read_team_cases(shipped.resolve_cases(args.cases), world)
    except ValueError as err:
        raise UsageError(str(err)) from None


def evaluate(args) -> int:
    from deepcov.eval.scoring import evaluation_world
    from deepcov.sim.config import WorldConfig
    from deepcov.sim.team import TeamGreedy, TeamWorld, run_team
    from deepcov.sim.team_oracle import joint_optimum
    from deepcov.util.devices import resolve_device

    if args.policy not in (None, "greedy"):
        raise UsageError("a team cases file is scored with --policy greedy or a team --checkpoint")
    device = resolve_device(args.device)
    world = evaluation_world(WorldConfig(), device=device)
    policy, label = TeamGreedy(), "greedy team"
    if args.checkpoint is not None:  # the cases are read in the checkpoint's world
        policy, world, label = team_policy(args.checkpoint, device=device)
    objects, starts = _read(args, world)
    if args.checkpoint is not None and not policy.plays(starts.shape[1]):
        raise UsageError(
            f"--checkpoint {args.checkpoint}: a team of {policy.n_agents}, the cases give {starts.shape[1]}"
        )
    team = TeamWorld(world, starts.shape[1])
    if args.search is not None:
        policy, label = searched(policy, args.search, team), f"{label} + search {args.search}"
    state = team.reset(shapes=world.as_objects(objects), start_cells=starts.to(world.device))
    run = run_team(team, state, policy)
    results = []
    for i in range(len(starts)):
        best = joint_optimum(world, objects[i], starts[i].tolist()).steps
        steps, success = int(run["steps"][i]), bool(run["success"][i])
        results.append(
            dict(
                start_cells=starts[i].tolist(),
                steps=steps,
                success=success,
                collisions=int(run["collisions"][i]),
                optimal_steps=best if best >= 0 else None,
                ratio_to_optimal=steps / best if success and best > 0 else None,
            )
        )
    ok = [r for r in results if r["success"]]
    ratios = [r["ratio_to_optimal"] for r in ok if r["ratio_to_optimal"] is not None]
    best = [r["optimal_steps"] for r in results if r["optimal_steps"] is not None]
    summary = dict(
        episodes=len(results),
        agents=int(starts.shape[1]),
        success_rate=len(ok) / len(results),
        mean_steps=sum(r["steps"] for r in ok) / len(ok) if ok else None,
        ratio_to_optimal=sum(ratios) / len(ratios) if ratios else None,
        collisions=sum(r["collisions"] for r in results) / len(results),
        mean_optimal_steps=sum(best) / len(best) if best else None,
        policy=label,
    )
    if args.search is not None:
        summary.update(search_fields(policy))
    if args.json:
        print(jsonio.dumps({"results": results, "summary": summary}))
        return 0
    for i, r in enumerate(results):
        print(
            f"case {i} starts {r['start_cells']}: steps {r['steps']:3d}  success {str(r['success']):5s}  "
            f"collisions {r['collisions']}  joint optimum {number(r['optimal_steps'], 'd')}  "
            f"ratio {number(r['ratio_to_optimal'], '.2f')}"
        )
    print(
        f"{summary['episodes']} episodes of {summary['agents']} agents ({label}): success rate "
        f"{summary['success_rate']:.3f}, mean steps (successful) {number(summary['mean_steps'])}, ratio to the "
        f"joint optimum {number(summary['ratio_to_optimal'], '.3f')}, collisions per episode "
        f"{summary['collisions']:.2f}"
        + (f", {summary['ms_per_decision']:.1f} ms per decision" if args.search is not None else "")
    )
    return 0


def render(args) -> int:
    import torch

    from deepcov.sim.config import WorldConfig
    from deepcov.sim.team import TeamGreedy, TeamWorld
    from deepcov.sim.team_draw import record, save_team_gif, team_figure
    from deepcov.sim.world import World
    from deepcov.util.devices import resolve_device
    from deepcov.util.files import save_figure, writing
    from deepcov.worlds.plane import shape_of

    if not (args.greedy or args.checkpoint):
        raise UsageError("--start-cells draws a team episode: it goes with --greedy or a team --checkpoint")
    shape = shape_of(args)
    device = resolve_device(args.device)
    world = World(WorldConfig(), device=device)
    starts = list(args.start_cells)
    policy, label = TeamGreedy(), f"greedy team of {len(starts)}"
    if args.checkpoint:
        policy, world, label = team_policy(args.checkpoint, len(starts), device=device)
    free = world.objects(world.as_objects(torch.as_tensor(shape, dtype=torch.float64)))["free"][0]
    if len(set(starts)) != len(starts) or not all(0 <= s < free.numel() and bool(free[s]) for s in starts):
        raise UsageError(f"--start-cells {starts}: give distinct free cells")
    team = TeamWorld(world, len(starts))
    if args.search is not None:
        policy, label = searched(policy, args.search, team), f"{label} + search {args.search}"
    episode = record(team, shape, starts, policy)
    with writing(args.out):
        if str(args.out).lower().endswith(".gif"):
            n = save_team_gif(world, episode, args.out, title=label, dpi=min(args.dpi, 100))
            print(f"wrote {args.out} ({n} frames: the start and {n - 1} steps)")
            return 0
        save_figure(team_figure(world, episode, label), args.out, dpi=args.dpi)
    print(f"wrote {args.out}")
    return 0


def compare(args) -> int:
    """The team checkpoints (``--team``, default the shipped ``team2`` when the cases have 2 agents and it
    exists), the greedy team and a random team (seeded by ``--seed``) on a team cases file, beside the joint
    optimum: one row each, ``{"learner", "checkpoint", "success_rate", "mean_steps", "ratio_to_optimal",
    "collisions"}`` (``evaluate``'s summary fields)."""
    import torch

    from deepcov.eval.scoring import evaluation_world, summarize
    from deepcov.runs import shipped
    from deepcov.sim.config import WorldConfig
    from deepcov.sim.team import TeamGreedy, TeamWorld, run_team
    from deepcov.sim.team_oracle import joint_optimum
    from deepcov.util.devices import resolve_device

    device = resolve_device(args.device)
    paths = list(args.team or [])
    if not paths and shipped.checkpoint("team2").is_file():
        paths = ["team2"]
    entrants = [(f"team ({p})", p, *team_policy(p, None, "--team", device)[:2]) for p in paths]
    world = entrants[0][3] if entrants else evaluation_world(WorldConfig(), device=device)  # the cases' world
    objects, starts = _read(args, world)
    k = starts.shape[1]
    if not args.team and entrants and not entrants[0][2].plays(k):
        entrants = []  # the shipped team2 plays teams of two only
    for name, _, policy, w in entrants:
        if not policy.plays(k) or w.config.random_objects() != world.config.random_objects():
            raise UsageError(f"--team {name}: not a team of {k} in the world of the first checkpoint")
    gen = torch.Generator(device=device).manual_seed(args.seed)

    def random_team(team, state):
        n = team.config.n_actions
        return torch.randint(0, n, state.cell.shape, generator=gen, device=state.cell.device)

    entrants = [
        (
            f"{name} + search {spec}" if spec else name,
            path,
            searched(policy, spec, TeamWorld(w, k)) if spec else policy,
            w,
        )
        for name, path, policy, w in entrants
        for spec in (None, *(args.search or ()))
    ]
    if args.search and not entrants:
        raise UsageError(f"compare --search: no team checkpoint of {k} agents to search (name them with --team)")
    entrants += [("greedy team", None, TeamGreedy(), world), ("random team", None, random_team, world)]
    optimum = [joint_optimum(world, objects[i], starts[i].tolist()).steps for i in range(len(starts))]
    rows = []
    for name, path, policy, w in entrants:
        team = TeamWorld(w, k)
        state = team.reset(shapes=w.as_objects(objects), start_cells=starts.to(w.device))
        with torch.no_grad():
            out = run_team(team, state, policy)
        results = [
            dict(steps=int(s), success=bool(ok), collisions=int(c), covered=int(v))
            for s, ok, c, v in zip(out["steps"], out["success"], out["collisions"], out["covered"], strict=True)
        ]
        summary = summarize(results, [o if o > 0 else None for o in optimum])
        rows.append(dict(learner=name, checkpoint=path, **{key: summary[key] for key in _ROW}))
        if args.search:
            rows[-1].update(search_fields(policy))
    solvable = [o for o in optimum if o >= 0]
    rows.append(
        dict(
            learner="joint optimum",
            checkpoint=None,
            success_rate=len(solvable) / len(optimum),
            mean_steps=sum(solvable) / len(solvable) if solvable else None,
            ratio_to_optimal=1.0 if solvable else None,
            collisions=0.0,
        )
    )
    if args.json:
        print(jsonio.dumps({"rows": rows}))
        return 0
    print(f"{len(starts)} cases of {k} agents: cases file {args.cases}")
    print(f"{'learner':40s} {'success':>8s} {'mean steps':>10s} {'ratio':>7s} {'collisions':>10s}")
    for r in rows:
        print(
            f"{r['learner']:40s} {r['success_rate']:8.3f} {number(r['mean_steps'], '10.2f')} "
            f"{number(r['ratio_to_optimal'], '7.3f')} {r['collisions']:10.2f}"
        )
    print("mean steps and ratio (steps / the joint optimum of the same case): over each row's successful episodes")
    return 0


_ROW = ("success_rate", "mean_steps", "ratio_to_optimal", "collisions")


def _recognises(args) -> bool:
    if args.command == "render":
        return getattr(args, "start_cells", None) is not None
    return getattr(args, "cases", None) is not None and is_team_cases(_resolved(args.cases))


def _resolved(name: str) -> str | None:
    from deepcov.runs import shipped

    try:
        return str(shipped.resolve_cases(name))
    except ValueError:
        return None


KIND = WorldKind(
    name="team",
    title="a team cases file (start_cells)",
    recognises=_recognises,
    commands={"evaluate": evaluate, "compare": compare, "render": render},
    honours={
        "evaluate": frozenset({"policy", "checkpoint", "cases", "json", "device", "search"}),
        "compare": frozenset({"cases", "team", "seed", "json", "device", "search"}),
        "render": frozenset(
            {"greedy", "checkpoint", "a", "b", "c", "points", "start_cells", "out", "dpi", "device", "search"}
        ),
    },
    hints={k: "team checkpoints go with --team" for k in ("tabular", "dqn", "sweep", "checkpoint")}
    | {"uncoverable": "a team's starts that cannot cover every point are always refused"},
)
