"""What the team envs need of a world, one small class per world, so that one PettingZoo env
(``pettingzoo_env``) and one TorchRL env (``torchrl_team``) serve every team world.

A team world (``TeamWorld`` in 2D, ``TeamWorld3D`` in 3D) already satisfies ``deepcov.sim.interface.CoverageWorld``
(``step``, ``n_actions``, ``action_shape`` (K,)); what differs between worlds is only how episodes start (an
object and K cells, or a scene and K poses), each agent's observation, and a few names. ``PlaneTeam`` and
``SpaceTeam`` say that:

- ``team``, ``n_agents``, ``observation_size``, ``observe(state) -> [B, K, D]``, ``bounds() -> (low, high) [D]``;
- ``reset(n, given) -> state`` and ``reset_where(state, mask, given)``, ``given`` a dict of the world's own reset
  entries (``reset_keys``, each [B, ...] or None: drawn);
- ``steps(state) -> [B]`` and ``new_targets(outcome) -> [B]`` (what a step newly covered, for the infos);
- ``compact(state) -> dict`` (optional entries the TorchRL env adds to every observation, e.g. the 3D state the
  team learner replays).
"""

from __future__ import annotations

import torch

from deepcov.sim.interface import replace_rows
from deepcov.sim.observations import get_builder
from deepcov.sim.team import TeamWorld, observation_bounds, observation_size, observe
from deepcov.sim.world import World
from deepcov.sim3d.team import TeamState3D, TeamWorld3D
from deepcov.sim3d.team_observations import TeamLookahead3D, team_observation_bounds, team_observation_size
from deepcov.sim3d.world import Pose, World3D


class PlaneTeam:
    """K cameras around a 2D object (team.md): reset entries ``shapes`` ([B, 3] or points [B, P, 2]) and
    ``start_cells`` [B, K]; each agent's observation ``deepcov.sim.team.observe`` with the single-agent builder
    ``observation`` and the teammates encoded as ``teammates`` says ("ordered" or "nearest")."""

    reset_keys = ("shapes", "start_cells")

    def __init__(self, world: World, n_agents: int, observation: str = "plain", teammates: str = "ordered"):
        self.world, self.team, self.n_agents = world, TeamWorld(world, n_agents), n_agents
        self.observation, self.build, self.teammates = observation, get_builder(observation), teammates
        self.observation_size = observation_size(world, n_agents, observation, teammates)
        self.dtype = world.dtype

    def observe(self, state) -> torch.Tensor:
        return observe(self.world, state, self.build, self.teammates)

    def bounds(self) -> tuple[torch.Tensor, torch.Tensor]:
        if self.observation != "plain":
            raise ValueError(f"observation bounds are known for plain observations only (not {self.observation})")
        return observation_bounds(self.world, self.n_agents, self.teammates)

    def reset(self, n: int, given: dict):
        return self.team.reset(batch_size=n, **given)

    def reset_where(self, state, mask: torch.Tensor, given: dict):
        return self.team.reset_where(state, mask, **given)

    def steps(self, state) -> torch.Tensor:
        return state.t

    def new_targets(self, outcome) -> torch.Tensor:
        return outcome.state.n_new

    def compact(self, state) -> dict:
        return {}


class SpaceTeam:
    """K cameras in the 3D world's scenes (world3d.md §13): reset entries ``scene`` [B] (indices into
    ``world.scenes``; drawn uniformly by the world's generator when not given) and ``start`` [B, K, 4] (cell, pan,
    tilt, zoom of every camera; drawn by ``TeamWorld3D.reset`` when not given); each camera's observation
    ``deepcov.sim3d.team_observations``. ``compact`` is the state itself (scene, poses, packed coverage): what
    the team learner stores in its replay buffer instead of the observations (5-6 kB a camera)."""

    reset_keys = ("scene", "start")

    def __init__(self, world: World3D, n_agents: int):
        self.world, self.team, self.n_agents = world, TeamWorld3D(world, n_agents), n_agents
        self.observe = TeamLookahead3D(world)
        self.observation_size = team_observation_size(world.config, n_agents)
        self.dtype = torch.float32

    def bounds(self) -> tuple[torch.Tensor, torch.Tensor]:
        return team_observation_bounds(self.world, self.n_agents)

    def reset(self, n: int, given: dict) -> TeamState3D:
        w = self.world
        scene, start = given.get("scene"), given.get("start")
        if scene is None:
            scene = torch.randint(w.n_scenes, (n,), generator=w.generator, device=w.device)
        scene = torch.as_tensor(scene, dtype=torch.long, device=w.device).reshape(-1)
        if bool(((scene < 0) | (scene >= w.n_scenes)).any()):
            raise ValueError(f"a reset scene must lie in 0 .. {w.n_scenes - 1}")
        if start is not None:
            start = torch.as_tensor(start, dtype=torch.long, device=w.device).reshape(scene.shape[0], self.n_agents, 4)
            start = Pose(*start.unbind(-1))
        return self.team.reset(scene, start)

    def reset_where(self, state: TeamState3D, mask: torch.Tensor, given: dict) -> TeamState3D:
        idx = mask.reshape(-1).nonzero().squeeze(1)
        if idx.numel() == 0:
            return state
        return replace_rows(state, idx, self.reset(idx.numel(), given))

    def steps(self, state: TeamState3D) -> torch.Tensor:
        return state.steps

    def new_targets(self, outcome) -> torch.Tensor:
        return outcome.new

    def compact(self, state: TeamState3D) -> dict:
        pose = torch.stack([state.cell, state.pan, state.tilt, state.zoom], -1)
        return dict(scene=state.scene, pose=pose, covered=state.covered)


def state_of_compact(scene: torch.Tensor, pose: torch.Tensor, covered: torch.Tensor, steps: torch.Tensor):
    """The ``TeamState3D`` of ``SpaceTeam.compact``'s entries (and the steps [B] or [B, 1]), any leading batch
    shape flattened."""
    k = pose.shape[-2]
    pose = pose.reshape(-1, k, 4)
    return TeamState3D(scene.reshape(-1), *pose.unbind(-1), covered.reshape(-1, covered.shape[-1]), steps.reshape(-1))
