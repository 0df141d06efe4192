"""Every learner on the same cases: tabular, DQN, greedy heuristic, random policy and the oracle.

A case is an object (a, b, c) and a free start cell (the ``evaluate`` cases format). Each
policy runs one greedy episode per case, batched over the cases (``run_episodes``; the
loop is over time only); the oracle's row is the exact fewest steps of each case
(``oracle.case_optimal_steps``).

Success means every target point (the object's coverable points, world.md §7) is covered
within ``max_steps``. Each row is ``evaluation.summarize`` of the learner's episodes
(docs/metrics.md): ``success_rate``; ``mean_steps`` of the successful episodes (for
``optimal``, the oracle's mean fewest steps over every case where full coverage is
possible); ``ratio_to_optimal``, the mean over the successful episodes of steps / the
oracle's fewest steps for the same case (1.0 for ``optimal``); ``collisions``, moves into
the object per episode (0 for ``optimal``: an optimal plan never collides, since staying
gives the same view one action index lower). A mean over no episode is ``None``.

World: every policy and the oracle run on one world, the checkpoints' world in
random-object mode (``evaluation_world``); checkpoints trained on different worlds
(objects aside) cannot be compared and are refused."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch
from tqdm import tqdm

from deepcov.eval.scoring import evaluation_world, reference_world, run_episodes, summarize
from deepcov.eval.search import Search, SearchSpec, q_function
from deepcov.learners import checkpoint_config, policy_for_checkpoint
from deepcov.runs import shipped
from deepcov.runs.checkpoints import CheckpointError, load_checkpoint
from deepcov.sim.cases import Cases
from deepcov.sim.config import WorldConfig
from deepcov.sim.oracle import case_optimal_steps
from deepcov.sim.policies import GreedyPolicy, random_policy

LEARNERS = ("tabular", "dqn", "greedy", "random", "optimal")
DEFAULT_CHECKPOINTS = {"tabular": "tabular_random", "dqn": "dqn"}  # shipped names
ROW_KEYS = ("learner", "checkpoint", "success_rate", "mean_steps", "ratio_to_optimal", "collisions")


@dataclass
class Comparison:
    """Rows in ``LEARNERS`` order (learners without a checkpoint left out; several checkpoints of one
    learner in the order given), and the per-case data.

    episodes: entrant label (as in ``load_learned``; the baselines' learner names) -> one
    ``{"steps", "success", "collisions", "covered"}`` per case (the
    oracle's: its fewest steps, success where full coverage is possible); optimum: long [n],
    the oracle's fewest steps per case, -1 where the P points cannot all be covered.
    """

    rows: list[dict]
    episodes: dict[str, list[dict]]
    optimum: torch.Tensor


def row(learner: str, episodes: list[dict], optimum: torch.Tensor, checkpoint: str | None = None) -> dict:
    """One row: the learner's name, its checkpoint (None for the baselines) and ``evaluation.summarize``
    of its episodes against the per-case optimum."""
    summary = summarize(episodes, optimum.tolist())
    return {"learner": learner, "checkpoint": checkpoint, **{k: summary[k] for k in ROW_KEYS[2:]}}


def oracle_episodes(optimum: torch.Tensor, n_points: int) -> list[dict]:
    """The oracle's row data in the episodes' format: steps = fewest steps, success = reachable."""
    return [
        {"steps": s, "success": s >= 0, "collisions": 0, "covered": n_points if s >= 0 else 0} for s in optimum.tolist()
    ]


def load_learned(
    paths: dict[str, str | list[str] | None], explicit: set[str], device: str | torch.device = "cpu"
) -> tuple[dict[str, tuple[dict, WorldConfig, str]], list[str]]:
    """Load the learned policies' checkpoints: label -> (checkpoint dict, its world config, its path).

    paths: learner -> one checkpoint path or several (None = not wanted). The label is the learner's
    name when it has one checkpoint, ``learner:path`` when it has several. A missing checkpoint the
    user named (``explicit``) raises CheckpointError (one line); a missing default one is skipped with
    a warning on stderr. Returns the loaded ones and the learners skipped.
    """
    loaded, skipped = {}, []
    for learner, given in paths.items():
        if given is None:
            continue
        many = [given] if isinstance(given, str | Path) else list(given)
        if len(set(map(str, many))) < len(many):
            raise CheckpointError(f"--{learner}: a checkpoint is named twice")
        for path in map(str, many):  # a file, or a shipped checkpoint's name (``deepcov.runs.shipped``)
            if learner not in explicit and not shipped.resolve_checkpoint(path).is_file():
                print(f"deepcov: warning: {learner}: default checkpoint {path} not found; row skipped", file=sys.stderr)
                skipped.append(learner)
                continue
            data = load_checkpoint(shipped.resolve_checkpoint(path))
            if data.get("learner") != learner:
                raise CheckpointError(f"--{learner} {path}: checkpoint was made by learner {data.get('learner')!r}")
            loaded[learner if len(many) == 1 else f"{learner}:{path}"] = (data, checkpoint_config(data).world, path)
    return loaded, skipped


def common_world(configs: dict[str, WorldConfig]) -> WorldConfig:
    """The world every entrant shares (objects aside: fixed objects and the training mix of families;
    ``--shapes`` draws bells); ValueError when checkpoints disagree."""
    worlds = {k: v.random_objects().model_copy(update={"families": {"bell": 1.0}}) for k, v in configs.items()}
    if not worlds:
        return WorldConfig()
    (first, base), *rest = worlds.items()
    for name, other in rest:
        if other != base:
            diff = [k for k in WorldConfig.model_fields if getattr(other, k) != getattr(base, k)]
            raise ValueError(f"the {first} and {name} checkpoints were trained on different worlds ({', '.join(diff)})")
    return base


def compare(
    cases: Cases,
    learned: dict[str, tuple[dict, WorldConfig]],
    world_config: WorldConfig | None = None,
    seed: int = 0,
    device: str | torch.device = "cpu",
    progress: bool = True,
    uncoverable: str = "refuse",
    searches: list[SearchSpec] = (),
) -> Comparison:
    """Run every learner on the cases and summarize (rows in ``LEARNERS`` order).

    cases: checked against ``world_config``'s evaluation world (``deepcov.sim.cases``); learned:
    ``load_learned``'s output; world_config: the world of the baselines (default: the checkpoints'
    common world); seed: the random policy's generator. A case whose points cannot all be covered
    (``cases.coverable``) is a failure for every learner, the oracle's included; on the grid, a case
    the oracle cannot cover within max_steps is refused (ValueError, one line) unless
    ``uncoverable="score"``, which scores it so too.

    searches: search specs (``deepcov.eval.search``); each learned checkpoint gets a row per search after its
    greedy row, with ``search`` (the spec), ``ms_per_case`` and ``ms_per_decision`` (planning time, all cases in
    one batch); the greedy rows then have ``search`` None and the oracle's row its ``ms_per_case``. Without
    searches the rows are as before. An entrant's label in ``episodes`` is ``label [spec]``.
    """
    config = world_config or common_world({k: w for k, (_, w, _) in learned.items()})
    world = evaluation_world(config, device)
    shapes, start_cells, coverable = cases.objects, cases.start_cells, cases.coverable
    generator = torch.Generator(device=world.device)
    generator.manual_seed(seed)
    policies: dict[str, Callable] = {}
    owner: dict[str, str] = {}  # a search entrant's label -> its checkpoint's label
    for k, (data, _, _) in learned.items():
        policies[k] = policy_for_checkpoint(data, world)
        for spec in searches:
            policies[f"{k} [{spec}]"], owner[f"{k} [{spec}]"] = Search(q_function(policies[k]), spec), k
    policies.update(greedy=GreedyPolicy(), random=random_policy(generator))
    bar = tqdm(total=len(policies) + 1, desc="compare", unit="learner", disable=not progress, leave=False)
    bar.set_postfix_str("optimal")
    t0 = time.perf_counter()
    optimum = case_optimal_steps(reference_world(world), shapes, start_cells).cpu()
    oracle_ms = 1e3 * (time.perf_counter() - t0) / max(len(cases), 1)
    optimum[~coverable] = -1  # the oracle covers the coverable points; success needs all P
    bar.update()
    if config.kinematics == "grid":  # the oracle is exact: -1 is coverable, but not within max_steps
        late = coverable & (optimum < 0)
        if uncoverable == "refuse" and bool(late.any()):
            i = int(late.nonzero()[0])
            raise ValueError(f"case {i}: its points cannot all be covered within max_steps={config.max_steps}")
        coverable = coverable & (optimum >= 0)
    episodes = {"optimal": oracle_episodes(optimum, config.n_points)}
    for learner, policy in policies.items():
        bar.set_postfix_str(learner)
        with torch.no_grad():
            episodes[learner] = run_episodes(world, policy, Cases(shapes, start_cells, coverable))
        bar.update()
    bar.close()

    def learner_of(label):
        label = owner.get(label, label)
        return learned[label][0]["learner"] if label in learned else label

    rows = []
    for k in sorted(episodes, key=lambda k: LEARNERS.index(learner_of(k))):  # stable: checkpoints in given order
        home = owner.get(k, k)
        rows.append(row(learner_of(k), episodes[k], optimum, learned[home][2] if home in learned else None))
        if searches:
            search = policies.get(k)
            rows[-1]["search"] = str(search.spec) if isinstance(search, Search) else None
            if isinstance(search, Search):
                rows[-1].update(search.times())
            elif k == "optimal":
                rows[-1]["ms_per_case"] = oracle_ms
    return Comparison(rows=rows, episodes=episodes, optimum=optimum)


def format_table(rows: list[dict]) -> str:
    """The rows as a fixed-width text table (Markdown-compatible)."""

    def num(v, fmt):
        return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)

    lines = [
        "| learner | success rate | mean steps (successful) | ratio to optimal | collisions per episode |",
        "|---|---:|---:|---:|---:|",
    ]
    timed = any("search" in r for r in rows)
    if timed:
        lines = [lines[0] + " ms per case | ms per decision |", lines[1] + "---:|---:|"]
    labels = [(r["learner"], r.get("search")) for r in rows]
    checkpoints = {r["checkpoint"] for r in rows if r["learner"] not in ("greedy", "random", "optimal")}
    for r in rows:
        many = labels.count((r["learner"], r.get("search"))) > 1 or (timed and len(checkpoints) > 1)
        label = f"{r['learner']} ({r['checkpoint']})" if many and r["checkpoint"] else r["learner"]
        if r.get("search"):
            label += f" + search {r['search']}"
        line = (
            f"| {label} | {num(r['success_rate'], '.3f')} | {num(r['mean_steps'], '.2f')} | "
            f"{num(r['ratio_to_optimal'], '.3f')} | {num(r['collisions'], '.3f')} |"
        )
        if timed:
            line += f" {num(r.get('ms_per_case'), '.1f')} | {num(r.get('ms_per_decision'), '.2f')} |"
        lines.append(line)
    return "\n".join(lines)
