"""One team episode per K, drawn side by side (docs/team_episodes.png, the README's "Several cameras").

The first held-out bell of ``deepcov/cases/heldout.json`` (seed ``HELDOUT_BELLS``), agent 0 at its ``start_cell``,
agents 1..K-1 drawn by ``deepcov.sim.team.team_starts`` with seed 31 (the cases of benchmarks/team_value.py and
team_learners.py). K = 1 is the shipped single-agent DQN (``dqn``); K >= 2 a team checkpoint given as ``K=CKPT``
(the shipped ``team2`` for K = 2 by default) or, without one, the greedy team. Each panel's title gives its
steps and the joint optimum of the same starts (``deepcov.sim.team_oracle``).

    python benchmarks/team_episodes.py [--case 0] [--checkpoint 3=runs/team3/checkpoint.pt ...]
        [--out docs/team_episodes.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from deepcov.learners import policy_for_checkpoint
from deepcov.runs import shipped
from deepcov.sim.cases import read_cases
from deepcov.sim.team import TeamGreedy, TeamWorld, team_starts
from deepcov.sim.team_draw import record, team_figure
from deepcov.sim.team_oracle import joint_optimum
from deepcov.sim.world import World
from deepcov.util.files import save_figure
from deepcov.worlds.team import team_policy

HELDOUT = Path(__file__).resolve().parents[1] / "deepcov" / "cases" / "heldout.json"


def single_agent(world: World):
    """The shipped single-agent DQN as a team of one: ``(team, state) -> [B, 1]``."""
    dqn = policy_for_checkpoint(shipped.checkpoint("dqn"), world)
    return lambda team, state: dqn(world, state.agent(world, 0))[:, None]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", type=int, default=0)
    parser.add_argument("--agents", type=int, nargs="+", default=[1, 2, 3, 4])
    parser.add_argument("--checkpoint", action="append", default=["2=team2"], metavar="K=CKPT")
    parser.add_argument("--out", default="docs/team_episodes.png")
    args = parser.parse_args()
    given = dict(spec.split("=", 1) for spec in args.checkpoint)
    world = World()
    cases = read_cases(HELDOUT, world)
    shape, start = cases.objects[args.case], int(cases.start_cells[args.case])
    fig = Figure(figsize=(4.2 * len(args.agents), 4.6), layout="constrained")
    FigureCanvasAgg(fig)
    for panel, k in enumerate(args.agents):
        starts = team_starts(world, shape, start, k, 31 + args.case)
        if k == 1:
            policy, w, label = single_agent(world), world, "one camera (dqn)"
        elif str(k) in given:
            policy, w, label = team_policy(given[str(k)], k)
            path = Path(given[str(k)])
            label = f"{k} cameras ({path.parent.name if path.stem == 'checkpoint' else path.stem})"
        else:
            policy, w, label = TeamGreedy(), world, f"{k} cameras (greedy team)"
        with torch.no_grad():
            episode = record(TeamWorld(w, k), shape.tolist(), starts, policy)
        best = joint_optimum(world, shape, starts).steps
        team_figure(
            w, episode, f"{label}; joint optimum {best} steps", ax=fig.add_subplot(1, len(args.agents), panel + 1)
        )
    save_figure(fig, args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
