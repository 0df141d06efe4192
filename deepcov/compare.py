"""Every learner on the same cases: tabular, DQN, greedy heuristic, random policy and the oracle (issue 5).

A case is an object (a, b, c) and a free start cell (the ``evaluate`` cases format). Each
policy runs one greedy episode per case, batched over the cases (``run_episodes``; the
loop is over time only); the oracle's row is the exact fewest steps of each case.

Success means every one of the P points is covered within ``max_steps`` (the evaluation
world's targets, SPEC §7). Row fields (``summarize``):

- ``success_rate``: successful episodes / cases;
- ``mean_steps``: mean steps of the successful episodes (``None`` when there are none);
  for ``optimal``, the oracle's mean fewest steps over every case where full coverage is
  possible (all cases of a set drawn by ``draw_cases``);
- ``mean_ratio_to_optimal``: mean over the successful episodes of steps / the oracle's
  fewest steps for the same case (1.0 for ``optimal``; ``None`` when nothing succeeded);
- ``collisions``: moves into the object, summed over all episodes (0 for ``optimal``: an
  optimal plan never collides, since staying gives the same view one action index lower).

World: every policy and the oracle run on one world, the checkpoints' world in
random-object mode (``evaluation_world``); checkpoints trained on different worlds
(objects aside) cannot be compared and are refused.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch
from tqdm import tqdm

from deepcov import shipped
from deepcov.config import WorldConfig
from deepcov.evaluation import check_cases, evaluation_world, policy_for_checkpoint, run_episodes, validation_set
from deepcov.policies import GreedyPolicy, random_policy
from deepcov.runs import CheckpointError, checkpoint_config, load_checkpoint
from deepcov.world import World

LEARNERS = ("tabular", "dqn", "greedy", "random", "optimal")
DEFAULT_CHECKPOINTS = {"tabular": shipped.TABULAR_RANDOM, "dqn": shipped.DQN}  # found from any directory
ROW_KEYS = ("learner", "success_rate", "mean_steps", "mean_ratio_to_optimal", "collisions")


@dataclass
class Comparison:
    """Rows in ``LEARNERS`` order (learners without a checkpoint left out), and the per-case data.

    episodes: learner -> one ``{"steps", "success", "collisions", "covered"}`` per case (the
    oracle's: its fewest steps, success where full coverage is possible); optimum: long [n],
    the oracle's fewest steps per case, -1 where the P points cannot all be covered.
    """

    rows: list[dict]
    episodes: dict[str, list[dict]]
    optimum: torch.Tensor


def optimal_steps(world: World, shapes: torch.Tensor, start_cells: torch.Tensor, chunk: int = 16) -> torch.Tensor:
    """The oracle's fewest steps to cover all P points from each case's start (SPEC §7, §9).

    shapes [n, 3], start_cells [n]. Returns long [n], -1 where some point cannot be covered
    within ``max_steps``. Each distinct shape is solved once (chunks bound the memory).
    """
    from deepcov.oracle import solve

    shapes = shapes.to(world.device, world.dtype)
    unique, inverse = torch.unique(shapes, dim=0, return_inverse=True)
    rows = []
    for s in range(0, unique.shape[0], chunk):  # chunks bound the memory, not a loop over cases
        obj = world.objects(unique[s : s + chunk])
        table = world.visibility_table(obj["points"])  # [m, C, K, P]
        targets = torch.ones(table.shape[0], table.shape[-1], dtype=torch.bool, device=world.device)
        rows.append(solve(world, table, obj["free"], targets)[:, :, 0].long())  # mask 0: nothing covered
    per_shape = torch.cat(rows)  # [u, C]
    return per_shape[inverse, start_cells.to(world.device)]


def draw_cases(world_config: WorldConfig, n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """n held-out cases drawn with ``seed`` by the learners' validation rule (``evaluation.validation_set``):
    random objects whose points are all coverable, and free start cells from which the oracle can cover
    every point (the rule of ``benchmarks/heldout_cases.json``).

    Choose a seed neither learner trained or validated on (training 0, tabular validation 12345, DQN
    validation 1000003). Returns shapes float64 [n, 3], start cells long [n].
    """
    if n < 1:
        raise ValueError(f"--shapes {n}: need at least one case")
    shapes, cells = validation_set(evaluation_world(world_config), n, seed)
    return shapes.cpu().to(torch.float64), cells.cpu()


def summarize(learner: str, episodes: list[dict], optimum: torch.Tensor) -> dict:
    """One row (see the module docstring for the definitions). episodes: n >= 1; optimum: long [n], per case."""
    wins = [(r["steps"], int(o)) for r, o in zip(episodes, optimum.tolist(), strict=True) if r["success"]]
    n = len(episodes)

    def mean(values):
        return sum(values) / len(values) if values else None

    return {
        "learner": learner,
        "success_rate": len(wins) / n,
        "mean_steps": mean([s for s, _ in wins]),
        "mean_ratio_to_optimal": mean([s / o for s, o in wins]),
        "collisions": sum(r["collisions"] for r in episodes),
    }


def oracle_episodes(optimum: torch.Tensor, n_points: int) -> list[dict]:
    """The oracle's row data in the episodes' format: steps = fewest steps, success = reachable."""
    return [
        {"steps": s, "success": s >= 0, "collisions": 0, "covered": n_points if s >= 0 else 0}
        for s in optimum.tolist()
    ]


def load_learned(
    paths: dict[str, str | None], explicit: set[str], device: str | torch.device = "cpu"
) -> tuple[dict[str, tuple[dict, WorldConfig]], list[str]]:
    """Load the learned policies' checkpoints: learner -> (checkpoint dict, its world config).

    paths: learner -> checkpoint path (None = not wanted). A missing checkpoint the user named
    (``explicit``) raises CheckpointError (one line); a missing default one is skipped with a
    warning on stderr. Returns the loaded ones and the names skipped.
    """
    loaded, skipped = {}, []
    for learner, path in paths.items():
        if path is None:
            continue
        if learner not in explicit and not Path(path).is_file():
            print(f"deepcov: warning: {learner}: default checkpoint {path} not found; row skipped", file=sys.stderr)
            skipped.append(learner)
            continue
        data = load_checkpoint(path)
        if data.get("learner") != learner:
            raise CheckpointError(f"--{learner} {path}: checkpoint was made by learner {data.get('learner')!r}")
        loaded[learner] = (data, checkpoint_config(data).world)
    return loaded, skipped


def common_world(configs: dict[str, WorldConfig]) -> WorldConfig:
    """The world every entrant shares (objects aside); ValueError when checkpoints disagree."""
    worlds = {k: v.model_copy(update={"shapes": None}) for k, v in configs.items()}
    if not worlds:
        return WorldConfig()
    (first, base), *rest = worlds.items()
    for name, other in rest:
        if other != base:
            diff = [k for k in WorldConfig.model_fields if getattr(other, k) != getattr(base, k)]
            raise ValueError(f"the {first} and {name} checkpoints were trained on different worlds ({', '.join(diff)})")
    return base


def compare(
    shapes: torch.Tensor,
    start_cells: torch.Tensor,
    learned: dict[str, tuple[dict, WorldConfig]],
    world_config: WorldConfig | None = None,
    seed: int = 0,
    device: str | torch.device = "cpu",
    progress: bool = True,
) -> Comparison:
    """Run every learner on the cases and summarize (rows in ``LEARNERS`` order).

    shapes [n, 3], start_cells [n]; learned: ``load_learned``'s output; world_config: the
    world of the baselines (default: the checkpoints' common world); seed: the random
    policy's generator. Raises ValueError (one line) for a bad case.
    """
    config = world_config or common_world({k: w for k, (_, w) in learned.items()})
    world = evaluation_world(config, device)
    check_cases(world, shapes, start_cells)
    generator = torch.Generator(device=world.device)
    generator.manual_seed(seed)
    policies: dict[str, Callable] = {k: policy_for_checkpoint(data, world) for k, (data, _) in learned.items()}
    policies.update(greedy=GreedyPolicy(), random=random_policy(generator))
    bar = tqdm(total=len(policies) + 1, desc="compare", unit="learner", disable=not progress, leave=False)
    bar.set_postfix_str("optimal")
    optimum = optimal_steps(world, shapes, start_cells).cpu()
    bar.update()
    episodes = {"optimal": oracle_episodes(optimum, config.n_points)}
    for learner, policy in policies.items():
        bar.set_postfix_str(learner)
        with torch.no_grad():
            episodes[learner] = run_episodes(world, policy, shapes, start_cells)
        bar.update()
    bar.close()
    rows = [summarize(k, episodes[k], optimum) for k in LEARNERS if k in episodes]
    return Comparison(rows=rows, episodes=episodes, optimum=optimum)


def format_table(rows: list[dict]) -> str:
    """The rows as a fixed-width text table (Markdown-compatible)."""

    def num(v, fmt):
        return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)

    lines = [
        "| learner | success rate | mean steps (successful) | mean steps / optimal | collisions |",
        "|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['learner']} | {num(r['success_rate'], '.3f')} | {num(r['mean_steps'], '.2f')} | "
            f"{num(r['mean_ratio_to_optimal'], '.3f')} | {r['collisions']} |"
        )
    return "\n".join(lines)
