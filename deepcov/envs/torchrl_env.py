"""TorchRL adapter: a batched, stateful ``EnvBase`` over one ``World``.

``CoverageTorchRLEnv(world, num_envs)`` has ``batch_size=[num_envs]``; it holds the
current ``State`` and only translates: actions in, the world's reward and done flags
out, the observation from a pluggable builder (``deepcov.sim.observations``). A partial
reset (the ``"_reset"`` mask a collector sends) re-draws only the masked entries through
``World.reset(state, mask)``. No geometry, reward or kinematics lives here.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from deepcov.sim.observations import Rich, get_builder, observation_size
from deepcov.sim.world import N_MOVES, State, World


class CoverageTorchRLEnv(EnvBase):
    """``num_envs`` coverage episodes stepped together (world.md §4-§7).

    world: the batched core (its device is the env's device); num_envs: batch size N;
    observation: name of a builder in ``deepcov.sim.observations.BUILDERS``.
    Keys: ``observation`` [N, D] float, ``action`` [N] long in 0..44, ``reward`` [N, 1],
    ``done``/``terminated``/``truncated`` [N, 1] bool, ``steps`` [N, 1] long (steps taken).
    ``reset(TensorDict(points=[N, P, 2] or shape=[N, 3], start_cell=[N]))`` fixes the objects and
    starts (with ``"_reset"``, only the masked rows are used).
    ``gain=True`` adds ``gain`` [N, A]: the points each action would newly cover from the current state
    (the ``rich`` observation's one-step look-ahead, as counts), a training target for an auxiliary loss
    (``loss.aux_gain_weight``) that no policy reads. ``collision=True`` adds ``collision`` [N, 9] bool: whether
    each move from the current cell walks into the object (world.md §4), the target of ``loss.aux_collision_weight``.
    """

    batch_locked = True

    def __init__(
        self, world: World, num_envs: int, observation: str = "plain", gain: bool = False, collision: bool = False
    ):
        super().__init__(device=world.device, batch_size=torch.Size([num_envs]))
        self.world = world
        self.observation_kind = observation
        self.build = get_builder(observation)
        self.state: State | None = None
        self.lookahead = Rich() if gain else None
        self.collision = collision
        n, dim, dt = num_envs, observation_size(world, observation), world.dtype
        self.observation_spec = Composite(
            observation=Unbounded(shape=(n, dim), dtype=dt, device=self.device),
            steps=Bounded(0, world.config.max_steps, shape=(n, 1), dtype=torch.long, device=self.device),
            shape=(n,),
            device=self.device,
        )
        if gain:
            self.observation_spec["gain"] = Unbounded(shape=(n, world.config.n_actions), dtype=dt, device=self.device)
        if collision:
            self.observation_spec["collision"] = Binary(
                n=N_MOVES, shape=(n, N_MOVES), dtype=torch.bool, device=self.device
            )
        self.action_spec = Categorical(world.config.n_actions, shape=(n,), device=self.device)
        self.reward_spec = Unbounded(shape=(n, 1), dtype=dt, device=self.device)
        flag = Categorical(2, shape=(n, 1), dtype=torch.bool, device=self.device)
        self.done_spec = Composite(
            done=flag, terminated=flag.clone(), truncated=flag.clone(), shape=(n,), device=self.device
        )

    def _observation(self) -> TensorDict:
        out = TensorDict(
            observation=self.build(self.world, self.state),
            steps=self.state.t[:, None],
            batch_size=self.batch_size,
            device=self.device,
        )
        if self.lookahead is not None:
            out["gain"] = self.gain(self.state)
        if self.collision:
            out["collision"] = self.world.grid_moves(self.state.free, self.state.cell[:, None])[0][:, 0]
        return out

    def gain(self, state: State) -> torch.Tensor:
        """Points each action newly covers from ``state`` [N, A] (counts): the ``rich`` builder's ``gain`` block."""
        rich = self.lookahead(self.world, state)
        columns = self.lookahead.blocks(self.world.config).index("gain").flatten().to(rich.device)
        return rich[:, columns] * self.world.config.n_points

    def _reset(self, tensordict: TensorDictBase | None) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        shapes, cells = self._given(tensordict)
        if self.state is None or mask is None:
            self.state = self.world.reset(batch_size=self.batch_size[0], shapes=shapes, start_cell=cells)
        else:
            mask = mask.reshape(-1)
            shapes = None if shapes is None else shapes[mask]
            cells = None if cells is None else cells[mask]
            self.state = self.world.reset(self.state, mask, shapes=shapes, start_cell=cells)
        out = self._observation()
        no = torch.zeros(*self.batch_size, 1, dtype=torch.bool, device=self.device)
        out.update(done=no, terminated=no.clone(), truncated=no.clone())
        return out

    def _given(self, tensordict: TensorDictBase | None):
        """The reset's fixed objects and starts: optional entries "shape" [N, 3] or "points" [N, P, 2]
        and "start_cell" [N] of the tensordict passed to ``reset`` (ValueError, one line, for bad points)."""
        if tensordict is None:
            return None, None
        shapes, points = tensordict.get("shape", None), tensordict.get("points", None)
        if shapes is not None and points is not None:
            raise ValueError("reset entries shape and points are exclusive: give the objects one way")
        if points is not None:
            from deepcov.sim.objects import check_points

            c = self.world.config
            for obj in torch.unique(points.reshape(-1, c.n_points, 2).double().cpu(), dim=0):
                check_points(obj, c.n_points, c.workspace, self.world.cell_centres.cpu())
            shapes = points
        cells = tensordict.get("start_cell", None)
        cells = None if cells is None else cells.reshape(-1).long()
        return (None if shapes is None else self.world.as_objects(shapes)), cells

    def world_action(self, action: torch.Tensor) -> torch.Tensor:
        """The ``action`` entry as the world's actions (the lattice's are its own; ``torchrl_continuous`` scales)."""
        return action

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        step = self.world.step(self.state, self.world_action(tensordict.get("action")))
        self.state = step.state
        out = self._observation()
        out.update(
            reward=step.reward[:, None],
            done=step.done[:, None],
            terminated=step.terminated[:, None],
            truncated=step.truncated[:, None],
        )
        return out

    def _set_seed(self, seed: int | None) -> None:
        self.world.seed(seed)
        self.state = None
