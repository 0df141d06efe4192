"""Play every episode of a batch to its end: the one episode loop of every world of the interface.

``play(world, policy, state)`` steps any ``CoverageWorld`` (one camera or a team, 2D or 3D, lattice or
continuous actions) under ``policy(world, state) -> action`` until every episode has terminated or been
truncated, and counts what scoring needs. The policy always sees the whole batch, finished episodes included
(planners that keep a plan per row, like the 3D cover-then-tour, rely on the rows staying put); a finished
episode's state is kept as it was when it ended, so its last state is what the caller reads.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import torch

from deepcov.sim.interface import index_state, replace_rows


@dataclass(frozen=True)
class Played:
    """The outcome of ``play``: every tensor is [B], on the world's device.

    state: each episode's state when it ended; steps: steps taken; success: every target covered (terminated);
    collisions: moves not made, summed over the episode (and over a team's cameras); reward: the return;
    seconds: the policy's decision time, all the batch together; states: the state before each step and the
    last one (T + 1 entries, each the whole batch), when ``play`` was asked to keep them."""

    state: object
    steps: torch.Tensor
    success: torch.Tensor
    collisions: torch.Tensor
    reward: torch.Tensor
    seconds: float
    states: list | None = None


def play(world, policy, state, keep_states: bool = False) -> Played:
    """Run every episode of ``state`` under ``policy`` to its end (see the module's docstring)."""
    b = state.batch_size
    device = world.device
    done = torch.zeros(b, dtype=torch.bool, device=device)
    success = torch.zeros_like(done)
    steps = torch.zeros(b, dtype=torch.long, device=device)
    collisions = torch.zeros_like(steps)
    reward = torch.zeros(b, device=device)  # takes the world's reward dtype at the first step
    states = [state] if keep_states else None
    seconds = 0.0
    while not bool(done.all()):  # one iteration per time step
        tic = time.perf_counter()
        action = policy(world, state)
        seconds += time.perf_counter() - tic
        out = world.step(state, action)
        live = ~done
        hit = out.collided.reshape(b, -1).sum(-1)  # a team's cameras each count
        steps += live.long()
        collisions += torch.where(live, hit, 0)
        reward = reward.to(out.reward.dtype) + torch.where(live, out.reward, 0)
        success |= live & out.terminated
        following = out.state
        if bool(done.any()):  # finished episodes keep the state they ended in
            ended = done.nonzero().squeeze(1)
            following = replace_rows(following, ended, index_state(state, ended))
        done = done | out.done
        state = following
        if keep_states:
            states.append(state)
    return Played(state, steps, success, collisions, reward, seconds, states)
