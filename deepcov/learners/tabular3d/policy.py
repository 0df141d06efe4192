"""The greedy policy of a 3D table, and the table's form in checkpoints.

A table is one row per state (pose, targets seen) the learner acted from, keyed ``pose * 2^n + mask``
(``case``), stored as ``{"keys": long [R] increasing, "visits": int32 [R], "n_actions": A, "entries": int32
[E], "values": float32 [E]}``: only the non-zero values, at ``row * A + action`` (a row's untried actions
keep the table's initial 0, so this is exact, and a few times smaller than the rows). The policy acts
greedily on the row of a state (ties: the lowest action). A state with no row, or in a scene that is not the
case the table learned (its ``fingerprint`` differs), falls back to greedy next-best-view
(``deepcov.sim3d.planners.GreedyNBV``); ``fallbacks`` counts those decisions out of ``decisions``.
"""

from __future__ import annotations

import torch

from deepcov.learners.tabular3d.case import fingerprint, masks, pose_of, target_bits
from deepcov.runs.checkpoints import CheckpointError, expect_learner
from deepcov.runs.config import RunConfig
from deepcov.sim3d.planners import GreedyNBV
from deepcov.sim3d.world import State3D, World3D


def table_from_rows(keys: torch.Tensor, values: torch.Tensor, visits: torch.Tensor) -> dict:
    """The checkpoint form of the rows (module docstring; sorted by key, on the CPU, float32)."""
    order = keys.argsort()
    flat = values[order].to("cpu", torch.float32).reshape(-1)
    entries = flat.nonzero().flatten()
    return dict(
        keys=keys[order].to("cpu", torch.long).clone(),
        visits=visits[order].to("cpu", torch.int32).clone(),
        n_actions=int(values.shape[1]),
        entries=entries.to(torch.int32),
        values=flat[entries].clone(),
    )


def dense_values(table: dict) -> torch.Tensor:
    """The rows of a checkpoint's table: float32 [R, A]."""
    rows, a = table["keys"].numel(), int(table["n_actions"])
    values = torch.zeros(rows * a)
    values[table["entries"].long()] = table["values"].float()
    return values.view(rows, a)


class Tabular3DPolicy:
    """Greedy policy of a 3D table: ``policy(world, state) -> [B]`` actions (module docstring)."""

    name = "tabular3d"

    def __init__(self, table: dict, case_fingerprint: str, n_targets: int):
        self.keys, self.values = table["keys"], dense_values(table)
        self.fingerprint, self.n_targets = case_fingerprint, n_targets
        self.fallback = GreedyNBV()
        self.fallbacks = 0  # decisions made by the fallback
        self.decisions = 0
        self._world, self._scenes = None, None  # the last world's scenes that are the table's case

    def matching_scenes(self, world: World3D) -> torch.Tensor:
        """bool [M]: the world's scenes whose dynamics are the table's case (cached per world)."""
        if self._world is not world:
            found = [fingerprint(world, m) == self.fingerprint for m in range(world.n_scenes)]
            self._world, self._scenes = world, torch.tensor(found, device=world.device)
        return self._scenes

    def rows(self, world: World3D, state: State3D) -> torch.Tensor:
        """The table's row of each state, -1 where it has none: long [B]."""
        b = state.batch_size
        keys, device = self.keys.to(world.device), world.device
        row = torch.full((b,), -1, dtype=torch.long, device=device)
        match = self.matching_scenes(world)[state.scene]
        for scene in state.scene[match].unique().tolist():
            here = (state.scene == scene).nonzero().flatten()
            mask = masks(world, state.covered[here], target_bits(world, scene))
            key = (pose_of(world, state.index(here)) << self.n_targets) | mask
            at = torch.searchsorted(keys, key).clamp(max=max(len(keys) - 1, 0))
            hit = keys[at] == key if len(keys) else torch.zeros_like(key, dtype=torch.bool)
            row[here[hit]] = at[hit]
        return row

    def __call__(self, world: World3D, state: State3D) -> torch.Tensor:
        row = self.rows(world, state)
        action = torch.zeros(state.batch_size, dtype=torch.long, device=world.device)
        known = row >= 0
        if bool(known.any()):
            action[known] = self.values.to(world.device)[row[known]].argmax(-1)
        unknown = (~known).nonzero().flatten()
        if unknown.numel():
            action[unknown] = self.fallback(world, state.index(unknown))
        self.fallbacks += int(unknown.numel())
        self.decisions += state.batch_size
        return action


def policy_from_checkpoint(data: dict, config: RunConfig, world: World3D) -> Tabular3DPolicy:
    """The greedy policy of a tabular3d checkpoint ``data`` (its stored config ``config``), for ``world``."""
    expect_learner(data, "tabular3d")
    try:
        table, case = data["table"], data["case"]
        keys, entries = table["keys"], table["entries"]
        if keys.dim() != 1 or entries.shape != table["values"].shape or table["visits"].shape != keys.shape:
            raise ValueError(f"keys {tuple(keys.shape)}, entries {tuple(entries.shape)} and values do not match")
        if entries.numel() and not 0 <= int(entries.min()) <= int(entries.max()) < keys.numel() * table["n_actions"]:
            raise ValueError("an entry lies outside the table")
        policy = Tabular3DPolicy(table, str(case["fingerprint"]), int(case["n_targets"]))
    except (KeyError, TypeError, AttributeError, ValueError, RuntimeError) as err:
        raise CheckpointError(f"tabular3d checkpoint is malformed ({type(err).__name__}: {err})") from None
    if not isinstance(world, World3D):
        raise CheckpointError("a tabular3d checkpoint acts in the 3D world (give 3D cases)")
    if policy.values.shape[1] != world.config.n_actions:
        raise CheckpointError(
            f"tabular3d checkpoint has {policy.values.shape[1]} actions; this 3D world has {world.config.n_actions}"
        )
    return policy
