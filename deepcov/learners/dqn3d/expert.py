"""A classical planner as the 3D DQN's demonstrator (DQfD's large-margin loss, as the 2D DQN uses its oracle).

There is no exact oracle in 3D: the demonstrator is a planner of ``sim3d.planners``. ``Demonstrations3D`` plays
it from random starts on the training meshes, with a fraction ``eps`` of random actions (states off its own
path), and labels every state it reaches with the planner's action there; with greedy next-best-view the label
is every action that ties for its most new targets (the planner's own choice among them is arbitrary). A planner
of whole episodes (cover-then-tour) is followed along its own plan from each start (``eps`` does not apply), every
state labelled with the plan's action (about 2 s an episode). The network is then pretrained to rank the
labelled actions first (``margin_loss``) and, with a weight, keeps that loss beside the TD loss.
"""

from __future__ import annotations

import torch

from deepcov.learners.dqn.expert import margin_loss
from deepcov.sim3d.world import STATE_FIELDS, State3D, World3D


class Demonstrations3D:
    """Labelled states of a planner on a world's meshes: ``states`` (a State3D of S rows) and ``labels`` [S, A]."""

    def __init__(self, world: World3D, planner, episodes: int, eps: float, horizon: int, gen: torch.Generator):
        from deepcov.sim3d.planners import try_actions

        self.world = world
        scenes = torch.randint(world.n_scenes, (episodes,), generator=gen).to(world.device)
        state = world.reset(scenes)
        if hasattr(planner, "plan"):  # a planner that plans whole episodes: its own path, labelled by its plan
            self.states, self.labels = _planned(world, planner, state, horizon)
            return
        rows, labels = [], []
        live = torch.ones(episodes, dtype=torch.bool, device=world.device)
        for _ in range(horizon):
            idx = live.nonzero().flatten()
            if idx.numel() == 0:
                break
            now = state.index(idx)
            action = planner(world, now)
            label = torch.nn.functional.one_hot(action, world.config.n_actions).bool()
            if getattr(planner, "name", "") == "greedy":
                _, gain, collided = try_actions(world, now)
                gain = torch.where(collided, -1, gain)
                best = gain.amax(-1, keepdim=True)
                label |= (gain == best) & (best > 0)  # every action tying for the most new targets
            rows.append(now)
            labels.append(label)
            explore = torch.rand(idx.numel(), generator=gen).to(world.device) < eps
            random = torch.randint(world.config.n_actions, (idx.numel(),), generator=gen).to(world.device)
            out = world.step(now, torch.where(explore, random, action))
            merged = {f: getattr(state, f).clone() for f in STATE_FIELDS}
            for f in STATE_FIELDS:
                merged[f][idx] = getattr(out.state, f)
            state = state.replace(**merged)
            live[idx] = ~out.done
        self.states = State3D(*(torch.cat([getattr(r, f) for r in rows]) for f in STATE_FIELDS))
        self.labels = torch.cat(labels)

    def __len__(self) -> int:
        return self.labels.shape[0]

    def loss(self, net, look, batch_size: int, margin: float, gen: torch.Generator | None = None) -> torch.Tensor:
        """The large-margin loss on ``batch_size`` labelled states drawn uniformly."""
        pick = torch.randint(len(self), (batch_size,), generator=gen).to(self.labels.device)
        return margin_loss(net(look(self.states.index(pick))), self.labels[pick], margin)


def _planned(world: World3D, planner, start: State3D, horizon: int) -> tuple[State3D, torch.Tensor]:
    """Every state along the planner's plan from each start, labelled with the plan's action there."""
    rows, actions = [], []
    planner.geometry = None
    for i in range(start.batch_size):
        state = start.index(torch.tensor([i], device=world.device))
        if planner.geometry is None:
            planner(world, state)  # builds its geometry for this world
        for action in planner.plan(world, state)[:horizon]:
            rows.append(state)
            actions.append(action)
            state = world.step(state, torch.tensor([action], device=world.device)).state
    states = State3D(*(torch.cat([getattr(r, f) for r in rows]) for f in STATE_FIELDS))
    labels = torch.nn.functional.one_hot(torch.tensor(actions, device=world.device), world.config.n_actions).bool()
    return states, labels
