"""Gymnasium adapter of the 3D world: one coverage episode of docs/world3d.md as a ``gymnasium.Env``.

``Coverage3DEnv`` wraps a ``World3D`` of one scene with batch size 1 and only translates: a flat action
in, the world's reward, flags and observation out; meshes, targets, visibility and rewards live in
``deepcov.sim3d``. Registered as ``deepcov/Coverage3D-v0`` when ``deepcov`` is imported.

Observation (a ``Dict``, N = config.n_points, C = config.n_cells; ``observation_space``):

- ``pose``: MultiDiscrete [C, pan_steps, n_tilts, n_zooms], the camera's (cell, pan step, tilt level, zoom
  level) indices (cell = i + nx * (j + ny * k));
- ``position``: float32 [3], the camera's position (its cell's centre), metres;
- ``covered``: MultiBinary [N], the targets seen so far;
- ``targets``: MultiBinary [N], the episode's targets: the points some free pose sees (world3d.md §3);
  a point no pose sees is no target and never covered;
- ``points``, ``normals``: float32 [N, 3], the surface points (metres) and their unit outward normals;
- ``steps``: Discrete(max_steps + 1), steps taken.

Action: ``Discrete(126)`` for the default config (``config.n_actions`` = 7 moves x 3 pan changes x 3 tilt
changes x n_zooms zoom levels), flat in the order of ``World3D.decode_action``:
``action = ((move * 3 + pan_change) * 3 + tilt_change) * n_zooms + zoom``; move 0 stays, 1..6 go +x, -x,
+y, -y, +z, -z; pan change 0 keeps, 1 turns counter-clockwise, 2 clockwise; tilt change 0 keeps, 1 raises,
2 lowers (clamped); zoom is the level the step uses (world3d.md §4).

Scenes: a reset without options draws a family (from ``families``) and a mesh seed (from ``seeds``, or any
seed) with the env's ``np_random``; options name a mesh file, a family or a seed (``Coverage3DEnv.reset``).
A scene (mesh, targets, visibility table) takes 0.1 to 1 s to build, so the last ``CACHE_SIZE`` are kept,
shared by every env of the process (``scene_world``).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import torch
from gymnasium import spaces
from pydantic import ValidationError

from deepcov.sim3d.config import World3DConfig
from deepcov.sim3d.families import FAMILIES, family_mesh
from deepcov.sim3d.mesh import GROUND_TOLERANCE, MeshError, load_mesh
from deepcov.sim3d.scene import make_scene
from deepcov.sim3d.world import Pose, State3D, World3D
from deepcov.util.settings import ConfigError, one_line

RESET_OPTIONS = ("mesh", "family", "seed", "start")
CACHE_SIZE = 32  # scenes (worlds of one scene) kept per process
SEED_BOUND = 2**31  # a mesh seed drawn by np_random lies in 0 .. SEED_BOUND - 1


# --------------------------------------------------------------------------- config and scenes
def world3d_config(config: World3DConfig | Mapping | None = None, **overrides: Any) -> World3DConfig:
    """A validated ``World3DConfig`` from a config (or its mapping) and field overrides.

    Raises TypeError naming a keyword that is no field, ``ConfigError`` (one line) for a bad value.
    """
    unknown = sorted(set(overrides) - set(World3DConfig.model_fields))
    if unknown:
        raise TypeError(f"unknown keyword argument(s) {', '.join(unknown)} (not a World3DConfig field)")
    if isinstance(config, World3DConfig):
        config = config.model_dump(mode="json")
    elif config is not None and not isinstance(config, Mapping):
        raise TypeError(f"config must be a World3DConfig or a mapping, got {type(config).__name__}")
    try:
        return World3DConfig.from_data({**(config or {}), **overrides})
    except ValidationError as err:
        raise ConfigError(f"world3d.{one_line(err)}") from None


_CACHE: OrderedDict[tuple, World3D] = OrderedDict()


def scene_world(
    config: World3DConfig, seed: int, family: str | None = None, mesh: str | Path | None = None, device="cpu"
) -> World3D:
    """The ``World3D`` of one scene: ``family``'s mesh drawn with ``seed``, or the mesh file ``mesh``, with
    config.n_points targets drawn with ``seed`` (``make_scene``). Cached (the last ``CACHE_SIZE``).

    Raises ``MeshError`` (one line) for an unknown family or a mesh file that cannot be used.
    """
    if (family is None) == (mesh is None):
        raise ValueError("a scene is a family's mesh or a mesh file: give exactly one")
    if mesh is not None:
        path = Path(mesh).expanduser().resolve()
        stat = path.stat() if path.is_file() else None
        source = ("mesh", str(path), stat and (stat.st_mtime_ns, stat.st_size))
    else:
        source = ("family", family)
    key = (config.model_dump_json(), str(torch.device(device)), source, int(seed))
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    m = load_mesh(mesh, config) if mesh is not None else family_mesh(family, int(seed), config)
    world = World3D(config, [make_scene(m, config, int(seed), device=device)], device=device)
    _CACHE[key] = world
    while len(_CACHE) > CACHE_SIZE:
        _CACHE.popitem(last=False)
    return world


# --------------------------------------------------------------------------- spaces and observations
def observation_space(config: World3DConfig) -> spaces.Dict:
    """The Dict observation space of the module docstring for ``config``."""
    n, w, h = config.n_points, config.half_width, config.height
    lo = np.array([-w, -w, 0.0], dtype=np.float32)
    hi = np.array([w, w, h], dtype=np.float32)
    low_points = np.broadcast_to(np.array([-w, -w, -GROUND_TOLERANCE], dtype=np.float32), (n, 3))
    return spaces.Dict(
        {
            "pose": spaces.MultiDiscrete(
                [config.n_cells, config.pan_steps, len(config.tilts_deg), config.n_zooms], dtype=np.int64
            ),
            "position": spaces.Box(lo, hi, dtype=np.float32),
            "covered": spaces.MultiBinary(n),
            "targets": spaces.MultiBinary(n),
            "points": spaces.Box(low_points, np.broadcast_to(hi, (n, 3)), dtype=np.float32),
            "normals": spaces.Box(-1.0, 1.0, shape=(n, 3), dtype=np.float32),
            "steps": spaces.Discrete(config.max_steps + 1),
        }
    )


def observe(world: World3D, state: State3D) -> dict[str, np.ndarray]:
    """The observations of every entry of ``state``: the Dict's keys, each with a leading batch dimension B."""
    n = world.config.n_points
    scenes = state.scene.tolist()
    points = np.stack([world.scenes[s].points.cpu().numpy() for s in scenes]).astype(np.float32)
    normals = np.stack([world.scenes[s].normals.cpu().numpy() for s in scenes]).astype(np.float32)
    pose = torch.stack([state.cell, state.pan, state.tilt, state.zoom], dim=-1)
    return {
        "pose": pose.cpu().numpy().astype(np.int64),
        "position": world.position(state).cpu().numpy().astype(np.float32),
        "covered": world.covered_mask(state)[:, :n].cpu().numpy().astype(np.int8),
        "targets": world.targets[state.scene][:, :n].cpu().numpy().astype(np.int8),
        "points": points,
        "normals": np.clip(normals, -1.0, 1.0),
        "steps": state.steps.cpu().numpy().astype(np.int64),
    }


# --------------------------------------------------------------------------- reset options
def parse_reset_options(options: Mapping | None) -> dict[str, Any]:
    """The reset options checked: {"mesh": PATH} or {"family": NAME}, {"seed": S}, {"start": (cell, pan,
    tilt, zoom)}; each may be left out. ValueError (one line) for an unknown key or a bad value, MeshError for
    a family that is none of ``FAMILIES`` (any family may be named, not only the env's ``families``)."""
    options = dict(options or {})
    unknown = sorted(set(options) - set(RESET_OPTIONS))
    if unknown:
        raise ValueError(f"unknown reset option(s) {', '.join(unknown)} (known: {', '.join(RESET_OPTIONS)})")
    out = {k: options.get(k) for k in RESET_OPTIONS}
    if out["mesh"] is not None and out["family"] is not None:
        raise ValueError("reset options mesh and family are exclusive: give the object one way")
    if out["mesh"] is not None and not isinstance(out["mesh"], (str, Path)):
        raise ValueError(f"reset option mesh must be a path to a mesh file, got {out['mesh']!r}")
    if out["family"] is not None and out["family"] not in FAMILIES:
        raise MeshError(f"unknown mesh family {out['family']!r} (known: {', '.join(FAMILIES)})")
    seed = out["seed"]
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
        raise ValueError(f"reset option seed must be a non-negative integer, got {seed!r}")
    if out["start"] is not None:
        raw = np.asarray(out["start"])
        if raw.shape != (4,) or not np.issubdtype(raw.dtype, np.integer):
            raise ValueError(f"reset option start must be 4 integers (cell, pan, tilt, zoom), got {out['start']!r}")
        out["start"] = [int(v) for v in raw]
    return out


def start_pose(world: World3D, start: Sequence[int]) -> Pose:
    """The start pose (cell, pan, tilt, zoom) of one environment, checked: indices in range, the cell free."""
    c = world.config
    names = ("cell", "pan", "tilt", "zoom")
    sizes = (c.n_cells, c.pan_steps, len(c.tilts_deg), c.n_zooms)
    for name, v, size in zip(names, start, sizes, strict=True):
        if not 0 <= v < size:
            raise ValueError(f"reset option start: {name} {v} is not in 0 .. {size - 1}")
    if not bool(world.free[0, start[0]]):
        raise ValueError(f"reset option start: cell {start[0]} collides with the mesh (not free)")
    return Pose(*(torch.tensor([v], device=world.device) for v in start))


class Coverage3DEnv(gymnasium.Env):
    """One coverage episode of docs/world3d.md on a ``World3D`` of one scene, batch size 1.

    Constructor: ``Coverage3DEnv(config=None, families=None, seeds=None, render_mode=None, device="cpu",
    **overrides)``; ``config`` is a ``World3DConfig`` or a mapping of its fields, ``overrides`` are fields
    (``n_points=64``, ``max_steps=100``, ...); any other keyword is a TypeError naming it. ``families``: the
    family names a reset without options draws from (default: all of ``FAMILIES``); ``seeds``: the mesh
    seeds it draws from (an int n for 0 .. n - 1 or a sequence; default: any seed, a new mesh every reset).

    ``reset(seed=, options=)``: ``seed`` re-seeds the env's ``np_random`` (which draws the family, the mesh
    seed and the start when the options do not fix them). Options:

    - ``{"mesh": PATH}``: a mesh file (OBJ, STL, PLY, ... through trimesh), used as given; ``MeshError``
      (one line) for a file that cannot be used;
    - ``{"family": NAME}``: a mesh of that family (``MeshError`` for an unknown one);
    - ``{"seed": S}``: the mesh seed: it draws the family's mesh, the targets on the surface and the start
      (and, without "family" or "mesh", the family: ``families[default_rng(S).integers(len(families))]``);
    - ``{"start": (cell, pan, tilt, zoom)}``: the start pose (ValueError when out of range or not free).

    Reset info: "mesh" (the mesh's name), "family" (or None), "seed", "targets" (how many), and
    "fraction_covered" 0.0. ``step`` returns the world's reward (world3d.md §7), ``terminated`` when every
    target is seen, ``truncated`` at ``max_steps`` (the world truncates; no ``TimeLimit`` is added), info
    "collided", "blocked" (bool), "new" (targets first seen by this step), "covered" (seen so far) and
    "fraction_covered" (of the targets).

    ``render_mode="rgb_array"``: ``render()`` is the scene as an H x W x 3 uint8 array (mesh, targets seen
    and not, the trajectory, the camera and its frustum; ``deepcov.sim3d.draw.state_frame``).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(
        self,
        config: World3DConfig | Mapping | None = None,
        families: Sequence[str] | None = None,
        seeds: int | Sequence[int] | None = None,
        render_mode: str | None = None,
        device: str | torch.device = "cpu",
        **overrides: Any,
    ):
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode {render_mode!r} is not offered (only 'rgb_array')")
        self.config = world3d_config(config, **overrides)
        if isinstance(families, str):
            families = [families]
        self.families = list(FAMILIES) if families is None else list(families)
        bad = [f for f in self.families if f not in FAMILIES]
        if not self.families or bad:
            raise MeshError(f"unknown mesh family {(bad or [''])[0]!r} (known: {', '.join(FAMILIES)})")
        self.seeds = list(range(seeds)) if isinstance(seeds, int) else None if seeds is None else list(seeds)
        if self.seeds is not None and not self.seeds:
            raise ValueError("seeds: give at least one mesh seed (or None for any)")
        self.render_mode = render_mode
        self.device = torch.device(device)
        self.observation_space = self.observation_space_of(self.config)
        self.action_space = self.action_space_of(self.config)
        from deepcov.sim3d.camera import cell_centres

        self.centres = cell_centres(self.config, torch.float32, self.device)  # the lattice's cell centres [C, 3]
        self.world: World3D | None = None
        self.state: State3D | None = None
        self.path: list[np.ndarray] = []  # the camera's positions, metres

    # the continuous-action env (``deepcov.envs.gym_continuous3d``) overrides these four
    observation_space_of = staticmethod(observation_space)

    @staticmethod
    def action_space_of(config: World3DConfig) -> spaces.Space:
        return spaces.Discrete(config.n_actions)

    def world_of(self, world: World3D) -> World3D:
        """The world an episode steps, from the scene's cached ``World3D``."""
        return world

    def world_action(self, action) -> torch.Tensor:
        """One action of ``action_space`` as the world's actions [1]; ValueError (one line) outside it."""
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in 0 .. {self.action_space.n - 1}")
        return torch.tensor([int(action)], device=self.device)

    def _position(self) -> np.ndarray:
        return self.world.position(self.state)[0].cpu().numpy()

    def _choose(self, opts: dict[str, Any]) -> tuple[str | None, int]:
        """The family (None for a mesh file) and the mesh seed of this reset."""
        seed = opts["seed"]
        if seed is None:
            pool = self.seeds
            seed = int(pool[self.np_random.integers(len(pool))]) if pool else int(self.np_random.integers(SEED_BOUND))
            pick = None
        else:
            pick = int(np.random.default_rng(int(seed)).integers(len(self.families)))
        if opts["mesh"] is not None:
            return None, int(seed)
        if opts["family"] is not None:
            return opts["family"], int(seed)
        return self.families[pick if pick is not None else int(self.np_random.integers(len(self.families)))], int(seed)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        opts = parse_reset_options(options)
        drawn_seed = opts["seed"] is None
        family, mesh_seed = self._choose(opts)
        world = self.world_of(scene_world(self.config, mesh_seed, family=family, mesh=opts["mesh"], device=self.device))
        start = None
        if opts["start"] is not None:
            start = start_pose(world, opts["start"])
        else:
            world.seed(int(self.np_random.integers(SEED_BOUND)) if drawn_seed else mesh_seed)
        self.world = world
        self.state = world.reset(torch.zeros(1, dtype=torch.long, device=self.device), start)
        self.path = [self._position()]
        info = {
            "mesh": world.scenes[0].mesh.name,
            "family": family,
            "seed": mesh_seed,
            "targets": int(world.targets[0].sum()),
            "fraction_covered": 0.0,
        }
        return self._obs(), info

    def _obs(self) -> dict[str, Any]:
        obs = observe(self.world, self.state)
        return {k: (v[0] if k != "steps" else int(v[0])) for k, v in obs.items()}

    def step(self, action):
        if self.state is None:
            raise RuntimeError("call reset() before step()")
        out = self.world.step(self.state, self.world_action(action))
        self.state = out.state
        self.path.append(self._position())
        info = {
            "collided": bool(out.collided[0]),
            "blocked": bool(out.blocked[0]),
            "new": int(out.new[0]),
            "covered": int(self.world.covered_mask(out.state)[0].sum()),
            "fraction_covered": float(self.world.fraction_covered(out.state)[0]),
        }
        return self._obs(), float(out.reward[0]), bool(out.terminated[0]), bool(out.truncated[0]), info

    def render(self):
        if self.render_mode is None:
            gymnasium.logger.warn("render() without a render_mode: make the env with render_mode='rgb_array'")
            return None
        if self.state is None:
            raise RuntimeError("call reset() before render()")
        from deepcov.sim3d.draw import state_frame

        return state_frame(self.world, self.state, path=np.stack(self.path))
