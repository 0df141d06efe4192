"""Gymnasium vector adapter: N coverage episodes stepped by one batched ``World``.

``CoverageVectorEnv`` holds one ``State`` of batch N; every call is a single batched
``World.step`` / ``World.reset`` (no loop over sub-environments), converted to numpy at
the boundary. Geometry, kinematics and rewards live in ``deepcov.sim.world``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from deepcov.envs.gym_env import (
    CoverageEnv,
    check_in_bounds,
    observation_space,
    observe,
    parse_reset_options,
    reset_info,
    step_info,
    tabular_info,
    world_config,
)
from deepcov.sim.config import WorldConfig
from deepcov.sim.observations import get_builder
from deepcov.sim.world import State, World


class CoverageVectorEnv(VectorEnv):
    """``num_envs`` episodes of ``CoverageEnv`` driven by one ``World`` of batch ``num_envs``.

    Constructor: ``CoverageVectorEnv(num_envs, config=None, observation="plain", device="cpu",
    **overrides)`` (``config``, ``observation`` and ``overrides`` as for ``CoverageEnv``; ``device``
    is where the world's tensors live, results are numpy). Spaces: ``single_observation_space`` is
    ``CoverageEnv``'s Box, ``observation_space`` its batch (float32 [N, D]); ``action_space`` is
    MultiDiscrete([45] * N).

    Autoreset: ``AutoresetMode.NEXT_STEP``, gymnasium's default, and exactly as its
    ``SyncVectorEnv`` does it. The step that ends an episode returns that episode's last
    observation, reward and flags; the next step ignores that entry's action, resets it
    (one masked ``World.reset`` for all such entries, objects and starts drawn by the
    world) and returns its first observation with reward 0, ``terminated`` and
    ``truncated`` False, and the reset info in place of the step info. A learner must not
    store that reset transition. Why NEXT_STEP: it is the mode every gymnasium vector wrapper
    supports (``NormalizeObservation`` accepts no other); it needs no per-entry object
    array of final observations (SAME_STEP's ``info["final_obs"]`` would cost a Python loop
    over finished entries); and the last observation of an episode is the returned one.

    Info follows gymnasium's vector convention: each key holds an array [N] (or [N, 3]) and
    ``"_" + key`` a bool mask of the entries it holds for. Step keys: collided, blocked
    (bool), covered, n_new (int64); reset keys: shape (float64 [N, 3]), points (float64 [N, P, 2]),
    cell (int64); both: tabular_state (int64, the paper's state index).

    ``reset(seed=, options=)``: an int seed re-seeds the world's generator (one generator
    for the batch, so a list of per-entry seeds is refused). Options: "shape" ((a, b, c) or
    [N, 3]) or "points" ([[x, y], ...] or [N, P, 2]), "start_cell" (k or [N]) and gymnasium's
    "reset_mask" (bool [N]: reset only those entries; shape and start rows are then taken at the
    masked entries).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}
    world_class = World  # the continuous-action env (``deepcov.envs.gym_continuous``) steps its own world

    def __init__(
        self,
        num_envs: int,
        config: WorldConfig | dict | None = None,
        observation: str = "plain",
        device: str | torch.device = "cpu",
        render_mode: str | None = None,
        **overrides: Any,
    ):
        if int(num_envs) < 1:
            raise ValueError(f"num_envs must be at least 1, got {num_envs}")
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not offered (none is); use `deepcov render`")
        self.num_envs = int(num_envs)
        self.world = self.world_class(world_config(config, caller=type(self).__name__, **overrides), device=device)
        self._build = get_builder(observation)
        self.single_observation_space = observation_space(self.world, observation)
        self.single_action_space = self.action_space_of(self.world)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.state: State | None = None
        self._autoreset = torch.zeros(self.num_envs, dtype=torch.bool, device=self.world.device)  # [N]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None and not isinstance(seed, (int, np.integer)):
            raise ValueError(f"seed must be one integer (one generator drives the batch), got {seed!r}")
        super().reset(seed=None if seed is None else int(seed))
        if seed is not None:
            self.world.seed(int(seed))
        options = dict(options or {})
        mask = self._reset_mask(options.pop("reset_mask", None))  # [N] bool numpy
        shapes, cells = parse_reset_options(options, self.world, self.num_envs)
        idx = torch.as_tensor(mask.nonzero()[0], device=self.world.device)
        shapes = None if shapes is None else shapes[idx]
        cells = None if cells is None else cells[idx]
        if mask.all():
            state = self.world.reset(batch_size=self.num_envs, shapes=shapes, start_cell=cells)
        else:
            state = self.world.reset(
                self.state, torch.as_tensor(mask, device=self.world.device), shapes=shapes, start_cell=cells
            )
        obs = observe(self.world, state, self._build)
        check_in_bounds(obs[mask], self.single_observation_space, shapes)
        self.state = state
        self._autoreset[torch.as_tensor(mask, device=self.world.device)] = False
        return obs, _masked({**reset_info(state), **tabular_info(self.world, state)}, mask)

    action_space_of = staticmethod(CoverageEnv.action_space_of)  # one sub-environment's

    def world_actions(self, actions: np.ndarray) -> torch.Tensor:
        """A batch of ``action_space`` as the world's actions [N]; ValueError (one line) outside it."""
        n_actions = self.single_action_space.n
        if actions.shape != (self.num_envs,) or not np.issubdtype(actions.dtype, np.integer):
            raise ValueError(f"actions must be {self.num_envs} integers, got an array of shape {actions.shape}")
        if ((actions < 0) | (actions >= n_actions)).any():
            raise ValueError(f"actions must lie in 0 .. {n_actions - 1}")
        return torch.as_tensor(actions, device=self.world.device)

    def _reset_mask(self, mask) -> np.ndarray:
        if mask is None:
            return np.ones(self.num_envs, dtype=np.bool_)
        mask = np.asarray(mask)
        if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
            raise ValueError(f"reset option reset_mask must be a bool array [{self.num_envs}] with a True entry")
        if self.state is None and not mask.all():
            raise ValueError("reset option reset_mask needs a first reset() of every entry")
        return mask

    def step(self, actions):
        if self.state is None:
            raise RuntimeError("call reset() before step()")
        out = self.world.step(self.state, self.world_actions(np.asarray(actions)))
        restart = self._autoreset  # [N] entries whose episode ended on the previous step
        self.state = self.world.reset(out.state, restart)
        terminated = out.terminated & ~restart
        truncated = out.truncated & ~restart
        reward = torch.where(restart, torch.zeros_like(out.reward), out.reward)
        self._autoreset = terminated | truncated
        restarted = restart.cpu().numpy()
        info = {**_masked(step_info(out), ~restarted), **_masked(reset_info(self.state), restarted)}
        info.update(tabular_info(self.world, self.state))  # every entry: the state returned
        info["_tabular_state"] = np.ones(self.num_envs, dtype=np.bool_)
        return (
            observe(self.world, self.state, self._build),
            reward.cpu().numpy().astype(np.float64),
            terminated.cpu().numpy().copy(),
            truncated.cpu().numpy().copy(),
            info,
        )


def _masked(values: dict[str, np.ndarray], mask: np.ndarray) -> dict[str, np.ndarray]:
    """Gymnasium's vector info: each key with its "_key" mask, zeros off the mask; {} when the mask is empty."""
    if not mask.any():
        return {}
    info = {}
    for key, value in values.items():
        value[~mask] = 0
        info[key], info[f"_{key}"] = value, mask.copy()
    return info
