"""TorchRL adapter of the 3D world: a batched, stateful ``EnvBase`` over a ``World3D`` (a library of scenes).

``Coverage3DTorchRLEnv(world, num_envs)`` has ``batch_size=[num_envs]``; it holds the current ``State3D``
and only translates: flat actions in (``World3D.decode_action``'s order, as the gymnasium env), the world's
reward and done flags out, the observation as the gymnasium env's Dict (``gym_env3d``) with a leading batch
dimension. A reset draws each environment's scene uniformly from the library (the world's generator) and
its start by ``World3D.reset``; a partial reset (the ``"_reset"`` mask a collector sends) re-draws only the
masked entries. No geometry, reward or visibility lives here.
"""

from __future__ import annotations

import dataclasses

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from deepcov.sim3d.camera import cell_centres
from deepcov.sim3d.world import Pose, State3D, World3D


def merge(state: State3D, mask: torch.Tensor, fresh: State3D) -> State3D:
    """``state`` with its rows ``mask`` [B] bool replaced by ``fresh`` (as many rows as ``mask`` is True)."""
    out = {}
    for f in dataclasses.fields(state):
        value = getattr(state, f.name).clone()
        value[mask] = getattr(fresh, f.name)
        out[f.name] = value
    return type(state)(**out)


class Coverage3DTorchRLEnv(EnvBase):
    """``num_envs`` 3D coverage episodes stepped together (docs/world3d.md §4-§7) on ``world``'s scenes.

    Keys (N = num_envs, P = world.n_points, the most targets of any scene; a scene with fewer pads its rows
    with zeros and False): ``pose`` [N, 4] long (cell, pan step, tilt level, zoom level), ``position`` [N, 3]
    metres, ``covered`` and ``targets`` [N, P] bool (seen so far; seen from some pose), ``points`` and
    ``normals`` [N, P, 3], ``steps`` [N, 1] long; ``action`` [N] long in 0 .. n_actions - 1; ``reward``
    [N, 1]; ``done``/``terminated``/``truncated`` [N, 1] bool.
    ``reset(TensorDict(scene=[N], start=[N, 4]))`` fixes the scenes (indices into ``world.scenes``) and the
    start poses (with ``"_reset"``, only the masked rows are used); a start is not checked here.
    """

    batch_locked = True

    def __init__(self, world: World3D, num_envs: int):
        super().__init__(device=world.device, batch_size=torch.Size([num_envs]))
        self.world = world
        self.state: State3D | None = None
        c, n, p, dev = world.config, num_envs, world.n_points, world.device
        self.centres = cell_centres(c, torch.float32, dev)
        self.points = torch.zeros(world.n_scenes, p, 3, device=dev)
        self.normals = torch.zeros(world.n_scenes, p, 3, device=dev)
        for m, s in enumerate(world.scenes):
            self.points[m, : s.points.shape[0]] = s.points.to(dev)
            self.normals[m, : s.points.shape[0]] = s.normals.to(dev)
        w, h = c.half_width, c.height
        top = torch.tensor([c.n_cells - 1, c.pan_steps - 1, len(c.tilts_deg) - 1, c.n_zooms - 1], device=dev)
        low = torch.tensor([-w, -w, 0.0], device=dev)
        high = torch.tensor([w, w, h], device=dev)
        self.observation_spec = Composite(
            pose=Bounded(
                torch.zeros_like(top).expand(n, 4), top.expand(n, 4), shape=(n, 4), dtype=torch.long, device=dev
            ),
            position=Bounded(low.expand(n, 3), high.expand(n, 3), shape=(n, 3), dtype=torch.float32, device=dev),
            covered=Binary(n=p, shape=(n, p), dtype=torch.bool, device=dev),
            targets=Binary(n=p, shape=(n, p), dtype=torch.bool, device=dev),
            points=Unbounded(shape=(n, p, 3), dtype=torch.float32, device=dev),
            normals=Bounded(-1.0, 1.0, shape=(n, p, 3), dtype=torch.float32, device=dev),
            steps=Bounded(0, c.max_steps, shape=(n, 1), dtype=torch.long, device=dev),
            shape=(n,),
            device=dev,
        )
        self.action_spec = Categorical(c.n_actions, shape=(n,), device=dev)
        self.reward_spec = Unbounded(shape=(n, 1), dtype=torch.float32, device=dev)
        flag = Categorical(2, shape=(n, 1), dtype=torch.bool, device=dev)
        self.done_spec = Composite(done=flag, terminated=flag.clone(), truncated=flag.clone(), shape=(n,), device=dev)

    def _observation(self) -> TensorDict:
        s = self.state
        return TensorDict(
            pose=torch.stack([s.cell, s.pan, s.tilt, s.zoom], dim=-1),
            position=self.world.position(s),
            covered=self.world.covered_mask(s),
            targets=self.world.targets[s.scene],
            points=self.points[s.scene],
            normals=self.normals[s.scene],
            steps=s.steps[:, None],
            batch_size=self.batch_size,
            device=self.device,
        )

    def world_action(self, action: torch.Tensor) -> torch.Tensor:
        """The ``action`` entry as the world's actions (the continuous env scales its box)."""
        return action

    def _draw(self, k: int, scene: torch.Tensor | None, start: torch.Tensor | None) -> State3D:
        if scene is None:
            scene = torch.randint(self.world.n_scenes, (k,), generator=self.world.generator, device=self.device)
        pose = None if start is None else Pose(*start.long().unbind(-1))
        return self.world.reset(scene.long(), pose)

    def _reset(self, tensordict: TensorDictBase | None) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        scene = None if tensordict is None else tensordict.get("scene", None)
        start = None if tensordict is None else tensordict.get("start", None)
        scene = None if scene is None else scene.reshape(-1).to(self.device)
        start = None if start is None else start.reshape(-1, 4).to(self.device)
        if scene is not None and ((scene < 0) | (scene >= self.world.n_scenes)).any():
            raise ValueError(f"reset entry scene must lie in 0 .. {self.world.n_scenes - 1}")
        if self.state is None or mask is None:
            self.state = self._draw(self.batch_size[0], scene, start)
        else:
            mask = mask.reshape(-1)
            fresh = self._draw(
                int(mask.sum()), None if scene is None else scene[mask], None if start is None else start[mask]
            )
            self.state = merge(self.state, mask, fresh)
        out = self._observation()
        no = torch.zeros(*self.batch_size, 1, dtype=torch.bool, device=self.device)
        out.update(done=no, terminated=no.clone(), truncated=no.clone())
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        step = self.world.step(self.state, self.world_action(tensordict.get("action")))
        self.state = step.state
        out = self._observation()
        out.update(
            reward=step.reward[:, None].float(),
            done=step.done[:, None],
            terminated=step.terminated[:, None],
            truncated=step.truncated[:, None],
        )
        return out

    def _set_seed(self, seed: int | None) -> None:
        self.world.seed(seed)
        self.state = None
