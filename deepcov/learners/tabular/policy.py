"""The greedy policy of a trained table, and the table's sparse form in checkpoints."""

from __future__ import annotations

import torch

from deepcov.runs.checkpoints import (
    CheckpointError,
    expect_learner,
)
from deepcov.runs.config import RunConfig
from deepcov.sim.observations import exact_index, n_exact_states, n_paper_states, paper_index
from deepcov.sim.world import State, World


def sparse_table(q: torch.Tensor) -> dict:
    """Compact exact storage of a Q table: the rows that hold any non-zero value, float32."""
    rows = (q != 0).any(-1).nonzero().squeeze(1)
    return dict(
        n_states=q.shape[0],
        n_actions=q.shape[1],
        rows=rows.to("cpu", torch.int32),
        values=q[rows].to("cpu", torch.float32).clone(),
    )


def dense_table(table: dict, device="cpu") -> torch.Tensor:
    q = torch.zeros(table["n_states"], table["n_actions"], device=device)
    q[table["rows"].long().to(device)] = table["values"].to(device)
    return q


class TabularPolicy:
    """Greedy policy of a Q table: ``policy(world, state) -> [B]`` actions (ties: lowest index); ``q_values``
    are the table's rows it acts on, for search at decision time (``deepcov.eval.search``)."""

    def __init__(self, q: torch.Tensor, kind: str, fixed_points: torch.Tensor | None):
        self.q, self.kind, self.fixed_points = q, kind, fixed_points

    def q_values(self, world: World, state: State) -> torch.Tensor:
        """The table's row of each state: [B, A] float, on the world's device."""
        if self.kind == "exact":
            row = exact_index(world, state, self.fixed_points)
        else:
            row = paper_index(world, state)
        return self.q[row.to(self.q.device)].to(world.device)

    def __call__(self, world: World, state: State) -> torch.Tensor:
        return self.q_values(world, state).argmax(-1)


def policy_from_checkpoint(data: dict, config: RunConfig, world: World) -> TabularPolicy:
    """The greedy policy of a tabular checkpoint ``data`` (its stored config ``config``), for states of ``world``."""
    expect_learner(data, "tabular")
    try:
        table, kind = data["table"], data["state"]
        q = dense_table(table, world.device)
    except (KeyError, TypeError, RuntimeError, ValueError) as err:
        raise CheckpointError(f"tabular checkpoint is malformed ({type(err).__name__}: {err})") from None
    given = config.world.shapes or config.world.points
    points = world.objects(world.as_objects(given))["points"] if given else None
    expected = n_exact_states(config.world) if kind == "exact" else n_paper_states(world.config)
    if q.shape != (expected, world.config.n_actions):
        raise CheckpointError(
            f"tabular checkpoint has a {tuple(q.shape)} table; this world needs ({expected}, {world.config.n_actions})"
        )
    return TabularPolicy(q, kind, points)
