"""Teams of cameras on the command line (team.md): ``evaluate`` and ``render`` for several agents.

- ``deepcov evaluate --policy greedy --cases TEAM.json [--json]``: a team cases file (entries with
  ``"start_cells": [k1, ..., kK]``) scored with the greedy team baseline (``deepcov.sim.team.TeamGreedy``),
  each result beside ``optimal_steps``, the joint optimum (``deepcov.sim.team_oracle``). There is no team
  learner yet, so no checkpoint.
- ``deepcov render --greedy --a A --b B --c C --start-cells K1 K2 ... --out FILE.png|.gif``: the greedy team's
  episode, each agent's trajectory and views in its own colour (``deepcov.sim.team_draw``).
"""

from __future__ import annotations

import json

from deepcov.cli.errors import UsageError
from deepcov.util import jsonio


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


def evaluate(args) -> int:
    from deepcov.sim.config import WorldConfig
    from deepcov.sim.team import TeamGreedy, TeamWorld, read_team_cases, run_team
    from deepcov.sim.team_oracle import joint_optimum
    from deepcov.sim.world import World
    from deepcov.util.devices import resolve_device

    if args.policy != "greedy" or args.checkpoint is not None:
        raise UsageError("a team cases file is scored with --policy greedy (there is no team checkpoint yet)")
    if args.search is not None:
        raise UsageError("--search does not go with a team cases file")
    world = World(WorldConfig(), device=resolve_device(args.device))
    try:
        objects, starts = read_team_cases(args.cases, world)
    except ValueError as err:
        raise UsageError(str(err)) from None
    team = TeamWorld(world, starts.shape[1])
    state = team.reset(shapes=world.as_objects(objects), start_cells=starts.to(world.device))
    run = run_team(team, state, TeamGreedy())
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
        policy="greedy team",
    )
    if args.json:
        print(jsonio.dumps({"results": results, "summary": summary}))
        return 0
    for i, r in enumerate(results):
        print(
            f"case {i} starts {r['start_cells']}: steps {r['steps']:3d}  success {str(r['success']):5s}  "
            f"collisions {r['collisions']}  joint optimum {_num(r['optimal_steps'], 'd')}  "
            f"ratio {_num(r['ratio_to_optimal'], '.2f')}"
        )
    print(
        f"{summary['episodes']} episodes of {summary['agents']} agents (greedy team): success rate "
        f"{summary['success_rate']:.3f}, mean steps (successful) {_num(summary['mean_steps'], '.2f')}, ratio to the "
        f"joint optimum {_num(summary['ratio_to_optimal'], '.3f')}, collisions per episode {summary['collisions']:.2f}"
    )
    return 0


def render(args, shape) -> int:
    import torch

    from deepcov.sim.config import WorldConfig
    from deepcov.sim.team import TeamGreedy, TeamWorld
    from deepcov.sim.team_draw import record, save_team_gif, team_figure
    from deepcov.sim.world import World
    from deepcov.util.files import save_figure

    if not args.greedy:
        raise UsageError("--start-cells draws a team episode of the greedy team: it goes with --greedy")
    world = World(WorldConfig())
    starts = list(args.start_cells)
    free = world.objects(world.as_objects(torch.as_tensor(shape, dtype=torch.float64)))["free"][0]
    if len(set(starts)) != len(starts) or not all(0 <= s < free.numel() and bool(free[s]) for s in starts):
        raise UsageError(f"--start-cells {starts}: give distinct free cells")
    episode = record(TeamWorld(world, len(starts)), shape, starts, TeamGreedy())
    label = f"greedy team of {len(starts)}"
    try:
        if str(args.out).lower().endswith(".gif"):
            n = save_team_gif(world, episode, args.out, title=label, dpi=min(args.dpi, 100))
            print(f"wrote {args.out} ({n} frames: the start and {n - 1} steps)")
            return 0
        save_figure(team_figure(world, episode, label), args.out, dpi=args.dpi)
    except (OSError, ValueError) as err:
        raise UsageError(f"cannot write {args.out}: {str(err).splitlines()[0]}") from None
    print(f"wrote {args.out}")
    return 0


def _num(value, spec: str) -> str:
    return "-" if value is None else format(value, spec)
