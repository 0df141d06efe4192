"""Gymnasium adapter: one coverage episode as a ``gymnasium.Env``.

``CoverageEnv`` wraps a ``World`` with batch size 1 and only translates: a numpy action
in, the world's reward, flags and observations out. Geometry, kinematics and rewards
live in ``deepcov.sim.world``; this module holds the pieces the single and the vector env
share: building the world config, the observation space, the conversion of a state to
numpy observations and the parsing of reset options.

Registered as ``deepcov/Coverage-v0`` when ``deepcov`` is imported (``deepcov/__init__.py``).
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
import torch
from gymnasium import spaces
from pydantic import ValidationError

from deepcov.sim.config import WorldConfig, check_shape
from deepcov.sim.observations import Builder, get_builder, observation_bounds, paper_index
from deepcov.sim.world import State, World
from deepcov.util.settings import ConfigError, unexpected_keyword

RESET_OPTIONS = ("shape", "points", "start_cell")


def world_config(
    config: WorldConfig | dict | None = None, *, caller: str = "world_config", **overrides: Any
) -> WorldConfig:
    """A validated ``WorldConfig`` from a config (or its dict) and field overrides.

    ``world_config(shapes=[(8, 8, 2)], kinematics="continuous")``; raises ``TypeError`` for an
    override that is not a field (so wrappers that probe keywords, TorchRL's ``GymEnv`` passing
    ``frameskip``, retry without it; ``caller`` is the name it gives) and ``ConfigError`` (one line)
    for an unknown key of ``config`` or a bad value.
    """
    unexpected_keyword(caller, overrides, WorldConfig.model_fields)
    if isinstance(config, WorldConfig):
        config = config.model_dump()
    try:
        return WorldConfig.from_data({**(config or {}), **overrides})
    except ValidationError as err:
        e = err.errors()[0]
        where = ".".join(str(p) for p in e["loc"]) or "world"
        raise ConfigError(f"world.{where}: {e['msg'].removeprefix('Value error, ')}") from None


def observation_space(world: World, kind: str = "plain") -> spaces.Box:
    """The flat observation space of builder ``kind`` (``deepcov.sim.observations.observation_bounds``)."""
    low, high = observation_bounds(world, kind)
    return spaces.Box(to_numpy(low, np.float32), to_numpy(high, np.float32), dtype=np.float32)


def to_numpy(x: torch.Tensor, dtype) -> np.ndarray:
    """A fresh numpy copy of ``x`` (never a view of the world's tensors)."""
    return np.array(x.detach().cpu().numpy(), dtype=dtype)


def observe(world: World, state: State, build: Builder) -> np.ndarray:
    """Batched numpy observations float32 [B, D] of the builder ``build``."""
    return to_numpy(build(world, state), np.float32)


def tabular_info(world: World, state: State) -> dict[str, np.ndarray]:
    """The paper's tabular state index (world.md §8) as info: "tabular_state" int64 [B]."""
    return {"tabular_state": to_numpy(paper_index(world, state), np.int64)}


def reset_info(state: State) -> dict[str, np.ndarray]:
    """What a reset drew: "shape" float64 [B, 3] (a, b, c), "points" float64 [B, P, 2] (the object) and
    "cell" int64 [B] start cell."""
    return {
        "shape": to_numpy(state.shape, np.float64),
        "points": to_numpy(state.points, np.float64),
        "cell": to_numpy(state.cell, np.int64),
    }


def step_info(step) -> dict[str, np.ndarray]:
    """Per-step facts of a ``world.Step``, each [B]: collided, blocked (bool), covered, n_new (int64)."""
    return {
        "collided": to_numpy(step.collided, np.bool_),
        "blocked": to_numpy(step.blocked, np.bool_),
        "covered": to_numpy(step.state.covered.sum(-1), np.int64),
        "n_new": to_numpy(step.state.n_new, np.int64),
    }


def parse_reset_options(options: dict | None, world: World, n: int) -> tuple[torch.Tensor | None, torch.Tensor | None]:
    """Objects (shapes [n, 3] or points [n, P, 2]) and start cells [n] from reset options (None where not given).

    options: {"shape": (a, b, c) or [n, 3]} or {"points": [[x, y], ...] (P of them) or [n, P, 2]},
    and {"start_cell": k or [n]}; each may be left out (then drawn by the world). Raises ValueError
    (one line) for an unknown key, a bad shape (``config.check_shape``), bad points
    (``objects.check_points``) or a start cell outside 0 .. C - 1; the world itself refuses a
    start cell that collides with the object.
    """
    options = options or {}
    unknown = sorted(set(options) - set(RESET_OPTIONS))
    if unknown:
        raise ValueError(f"unknown reset option(s) {', '.join(unknown)} (known: {', '.join(RESET_OPTIONS)})")
    shapes = cells = None
    if options.get("shape") is not None and options.get("points") is not None:
        raise ValueError("reset options shape and points are exclusive: give the object one way")
    if options.get("points") is not None:
        shapes = _points_option(options["points"], world, n)
    if options.get("shape") is not None:
        raw = np.asarray(options["shape"], dtype=np.float64)
        if raw.shape not in ((3,), (n, 3)):
            raise ValueError(f"reset option shape must be (a, b, c) or [{n}, 3], got an array of shape {raw.shape}")
        raw = np.broadcast_to(raw, (n, 3)).copy()
        for a, b, c in np.unique(raw, axis=0):  # validation of user input, once per reset
            check_shape(float(a), float(b), float(c), workspace=world.config.workspace)
        shapes = torch.as_tensor(raw, dtype=world.dtype, device=world.device)
    if options.get("start_cell") is not None:
        raw = np.asarray(options["start_cell"])
        n_cells, given = world.config.n_cells, options["start_cell"]
        if raw.shape not in ((), (n,)) or not np.issubdtype(raw.dtype, np.integer):
            raise ValueError(f"reset option start_cell must be an integer or [{n}] integers, got {given!r}")
        if ((raw < 0) | (raw >= n_cells)).any():
            raise ValueError(f"reset option start_cell must lie in 0 .. {n_cells - 1}, got {given!r}")
        cells = torch.as_tensor(np.broadcast_to(raw, (n,)).copy(), dtype=torch.long, device=world.device)
    return shapes, cells


def _points_option(given, world: World, n: int) -> torch.Tensor:
    from deepcov.sim.objects import check_points

    p = world.config.n_points
    try:
        raw = np.asarray(given, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"reset option points must be {p} [x, y] pairs of numbers or [{n}, {p}, 2]") from None
    if raw.shape not in ((p, 2), (n, p, 2)):
        raise ValueError(f"reset option points must be {p} [x, y] pairs or [{n}, {p}, 2], got shape {raw.shape}")
    raw = np.broadcast_to(raw, (n, p, 2)).copy()
    for obj in np.unique(raw, axis=0):  # validation of user input, once per reset
        try:
            check_points(obj, p, world.config.workspace, world.cell_centres)
        except ValueError as err:
            raise ValueError(f"reset option points: {err}") from None
    return torch.as_tensor(raw, dtype=world.dtype, device=world.device)


def check_in_bounds(obs: np.ndarray, space: spaces.Box, shapes: torch.Tensor | None) -> None:
    """Refuse (ValueError) reset shapes whose observation falls outside the declared Box."""
    if shapes is not None and not ((obs >= space.low) & (obs <= space.high)).all():
        raise ValueError(
            "reset option shape lies outside the observation bounds (the world's shape_ranges and fixed shapes); "
            "widen world.shape_ranges to use it"
        )


class CoverageEnv(gymnasium.Env):
    """One coverage episode of world.md §1-§7 on a ``World`` with batch size 1.

    Constructor: ``CoverageEnv(config=None, observation="plain", render_mode=None, device="cpu",
    **overrides)``; ``config`` is a ``WorldConfig`` (or its dict), ``overrides`` are its fields
    (``shapes=[(8, 8, 2)]``, ``kinematics="continuous"``, ``max_steps=50``, ...).

    Observation: a flat float32 ``Box`` of the builder ``observation`` (``deepcov.sim.observations``):
    ``plain`` [2 + K + P + 3] = ``observations.plain`` (position / W, one-hot of the last camera,
    coverage mask, (a, b, c) scaled so the random ranges map to [0, 1]; its bounds are exact, the
    shape entries widened to every fixed shape of the config, and a reset option shape outside
    them is refused); ``points`` adds the boundary points relative to the agent; ``rich`` and
    ``after`` add the one-step look-ahead (and the afterstates). Action: ``Discrete(45)``,
    move * 5 + camera (world.md §4).

    ``reset(seed=, options=)``: a seed re-seeds the world's generator (objects and start
    cells); options {"shape": (a, b, c)} or {"points": [[x, y], ...]}, and {"start_cell": k}, fix the
    object and the start (a point object's "shape" in the observation is ``objects.bell_equivalent``).
    Reset info: "shape" float64 [3], "points" float64 [P, 2], "cell" int, "tabular_state" (the paper's
    state index, world.md §8).
    ``step`` returns the world's reward (world.md §7), ``terminated`` at full coverage of the targets,
    ``truncated`` at ``max_steps`` (the world truncates; the registration adds no ``TimeLimit``),
    and info "collided", "blocked" (bool), "covered" (points covered so far), "n_new" (points first
    covered by this step) and "tabular_state".

    ``render_mode="rgb_array"``: ``render()`` returns the scene as an H x W x 3 uint8 array
    (object, free cells, agent, FOV and rays of the last camera, covered points; ``deepcov.sim.frames``).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}
    world_class = World  # the continuous-action env (``deepcov.envs.gym_continuous``) steps its own world

    def __init__(
        self,
        config: WorldConfig | dict | None = None,
        observation: str = "plain",
        render_mode: str | None = None,
        device: str | torch.device = "cpu",
        **overrides: Any,
    ):
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode {render_mode!r} is not offered (only 'rgb_array')")
        self.render_mode = render_mode
        self.world = self.world_class(world_config(config, caller=type(self).__name__, **overrides), device=device)
        self.observation = observation
        self._build = get_builder(observation)
        self.observation_space = observation_space(self.world, observation)
        self.action_space = self.action_space_of(self.world)
        self.state: State | None = None

    @staticmethod
    def action_space_of(world: World) -> spaces.Space:
        """``Discrete(45)``: move * 5 + camera (world.md §4)."""
        return spaces.Discrete(world.config.n_actions)

    def world_action(self, action) -> torch.Tensor:
        """One action of ``action_space`` as the world's actions [1]; ValueError (one line) outside it."""
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in 0 .. {self.action_space.n - 1}")
        return torch.tensor([int(action)], device=self.world.device)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.world.seed(seed)
        shapes, cells = parse_reset_options(options, self.world, 1)
        state = self.world.reset(batch_size=1, shapes=shapes, start_cell=cells)
        obs = observe(self.world, state, self._build)
        check_in_bounds(obs, self.observation_space, shapes)
        self.state = state
        info = reset_info(state)
        tab = tabular_info(self.world, state)["tabular_state"]
        first = {"shape": info["shape"][0], "points": info["points"][0], "cell": int(info["cell"][0])}
        return obs[0], {**first, "tabular_state": int(tab[0])}

    def step(self, action):
        if self.state is None:
            raise RuntimeError("call reset() before step()")
        out = self.world.step(self.state, self.world_action(action))
        self.state = out.state
        facts = {**step_info(out), **tabular_info(self.world, out.state)}
        info = {k: v[0].item() for k, v in facts.items()}
        obs = observe(self.world, out.state, self._build)[0]
        return obs, out.reward.item(), bool(out.terminated), bool(out.truncated), info

    def render(self):
        if self.render_mode is None:
            gymnasium.logger.warn("render() without a render_mode: make the env with render_mode='rgb_array'")
            return None
        if self.state is None:
            raise RuntimeError("call reset() before render()")
        from deepcov.sim.frames import state_frame

        return state_frame(self.world, self.state)
