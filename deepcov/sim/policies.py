"""Baseline policies on the batched world, and a batched episode runner (world.md §4, §7).

A policy is a callable ``policy(world, state) -> LongTensor [B]`` of actions
(move * K + camera). Both baselines work for grid and continuous kinematics, fixed and
random objects, and any batch size, with no Python loop over environments.
"""

from __future__ import annotations

import math

import torch

from deepcov.sim import geometry
from deepcov.sim.play import play
from deepcov.sim.world import N_MOVES, State, World


def random_policy(generator: torch.Generator | None = None):
    """A policy drawing actions uniformly from the 9 * K actions, from ``generator`` if given."""

    def policy(world: World, state: State) -> torch.Tensor:
        device = generator.device if generator is not None else world.device
        action = torch.randint(world.config.n_actions, (state.batch_size,), generator=generator, device=device)
        return action.to(world.device)

    return policy


class GreedyPolicy:
    """Cover the most new target points now; when nothing can be covered, head for the nearest uncovered one.

    Every one of the 45 actions is tried with ``World.step`` on a copy of the state (so
    blocked moves, collisions, the fixed-object table and continuous kinematics follow the
    world's own rules). The action covering the most uncovered target points without a
    collision wins, ties to the lowest action index. When no action covers anything, the
    agent takes the non-blocked, non-colliding move whose destination is nearest to the
    uncovered target point nearest to it now (ties to the lowest move; "stay" only when
    every move is blocked or collides), with the camera whose centre line points closest
    to that point from the destination (ties to the lowest camera index).

    chunk: environments evaluated at once (memory ~ 45 copies of a state per environment).
    """

    def __init__(self, chunk: int = 1024):
        self.chunk = chunk

    def __call__(self, world: World, state: State) -> torch.Tensor:
        b = state.batch_size
        if b <= self.chunk:
            return self._act(world, state)
        idx = torch.arange(b, device=world.device)
        return torch.cat([self._act(world, state.index(part)) for part in idx.split(self.chunk)])

    @staticmethod
    def _act(world: World, state: State) -> torch.Tensor:
        b, p = state.covered.shape
        k = world.config.n_cameras
        a = world.config.n_actions
        device = world.device
        actions = torch.arange(a, device=device)
        trial = world.step(state.index(torch.arange(b, device=device).repeat_interleave(a)), actions.repeat(b))
        wanted = state.targets & ~state.covered  # [B, P]
        safe = ~trial.collided.view(b, a)
        gain = (trial.state.covered.view(b, a, p) & wanted[:, None]).sum(-1).masked_fill(~safe, -1)  # [B, A]
        best_gain, cover_action = gain.max(dim=-1)  # first maximum: the lowest action index

        # Nothing to cover now: head for the nearest uncovered target point.
        far = torch.linalg.vector_norm(state.points - state.position[:, None], dim=-1).masked_fill(~wanted, math.inf)
        goal = state.points[torch.arange(b, device=device), far.argmin(-1)]  # [B, 2]
        dest = trial.state.position.view(b, N_MOVES, k, 2)[:, :, 0]  # [B, 9, 2]; camera does not move the agent
        moved = (safe & ~trial.blocked.view(b, a)).view(b, N_MOVES, k)[:, :, 0]
        moved[:, 0] = False  # staying never gets closer
        gap = torch.linalg.vector_norm(dest - goal[:, None], dim=-1).masked_fill(~moved, math.inf)  # [B, 9]
        move = torch.where(moved.any(-1), gap.argmin(-1), 0)
        look = goal - dest[torch.arange(b, device=device), move]  # [B, 2]
        axis = geometry.camera_axis(world.camera_theta)  # [K, 2] each camera's centre line, world.md §5
        camera = (look @ axis.T).argmax(-1)
        return torch.where(best_gain > 0, cover_action, move * k + camera)


def rollout(world: World, policy, state: State) -> dict[str, torch.Tensor]:
    """Run every episode of ``state`` to termination or truncation (``deepcov.sim.play.play``).

    Returns tensors [B]: ``steps`` (long, steps taken), ``success`` (bool, every target covered), ``collisions``
    (long), ``covered`` (long, target points covered at the end), ``return`` (float, summed reward).
    """
    played = play(world, policy, state)
    end = played.state
    return {
        "steps": played.steps,
        "success": played.success,
        "collisions": played.collisions,
        "covered": (end.covered & end.targets).sum(-1),
        "return": played.reward,
    }
