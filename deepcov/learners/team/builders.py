"""Builders of the team learner: the per-agent Q-network (shared parameters), the Q-actor on the team env's
grouped keys, the mixer and its loss (TorchRL's QMixerLoss) or the independent DQNs' loss, the replay buffer,
the greedy team policy and the validation against the joint optimum."""

from __future__ import annotations

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Categorical, LazyTensorStorage, RandomSampler, ReplayBuffer
from torchrl.modules import QMixer, QValueActor, QValueModule, VDNMixer
from torchrl.modules.models.multiagent import MultiAgentMLP
from torchrl.objectives import DQNLoss, QMixerLoss

from deepcov.learners.dqn.builders import ActionInNet
from deepcov.learners.dqn.replay import CompactObservations, ObservationCodec
from deepcov.runs.checkpoints import CheckpointError, load_checkpoint
from deepcov.sim.observations import get_builder
from deepcov.sim.team import TeamState, TeamWorld, observation_size, observe, run_team, teammate_size
from deepcov.sim.world import State, World

AGENT_KEYS = dict(obs=("agents", "observation"), value=("agents", "action_value"), action=("agents", "action"))


def make_network(
    world: World, k: int, observation: str, network: str, hidden: list[int], head: int, teammates: str = "ordered"
) -> nn.Module:
    """One agent's Q-network, obs [..., K, D] -> Q [..., K, A], its parameters shared by the K agents.

    action_in: ``ActionInNet`` (the 2D DQN's) on the single-agent look-ahead part of each agent's observation,
    the teammates' entries (its last ``teammate_size``: 2 (K - 1) "ordered", 9 "nearest", for any K) joining the
    state-wide features; mlp: TorchRL's ``MultiAgentMLP`` with ``share_params=True`` and ``centralized=False``."""
    d = observation_size(world, k, observation, teammates)
    if network == "mlp":
        n_actions = world.config.n_actions
        return MultiAgentMLP(
            d, n_actions, n_agents=k, centralized=False, share_params=True, depth=len(hidden), num_cells=hidden
        )
    layout = {name: index.to(world.device) for name, index in get_builder(observation).layout(world).items()}
    others = torch.arange(d - teammate_size(k, teammates), d, device=world.device)
    layout["glob"] = torch.cat([layout["glob"], others])  # the teammates: state-wide features
    return ActionInNet(layout, hidden, head)


def init_from_dqn(net: nn.Module, path: str) -> int:
    """Load a single-agent DQN checkpoint's ``action_in`` weights into ``net``: every tensor of the same shape is
    copied; the first trunk layer, wider here by the others' positions, gets the DQN's columns and zeros for the
    new ones (so the team starts as K copies of the DQN). Returns the tensors copied; CheckpointError (one line)
    for a checkpoint that does not fit."""
    from deepcov.runs import shipped

    data = load_checkpoint(shipped.resolve_checkpoint(path))
    if data.get("learner") != "dqn":
        raise CheckpointError(f"model.init_from {path}: made by learner {data.get('learner')!r}, not dqn")
    return widen_into(net, data["model"], f"model.init_from {path}")


def widen_into(net: nn.Module, given: dict, where: str) -> int:
    """Load a single agent's ``ActionInNet`` weights ``given`` into the team's ``net``: every tensor of the same
    shape is copied; a first layer wider here (the team's extra features come last) gets the given columns and
    zeros for the new ones, so the team starts as K copies of the single agent. Returns the tensors copied;
    CheckpointError (one line, starting with ``where``) for weights that do not fit."""
    own = net.state_dict()
    missing = [k for k in own if k not in given]
    if missing:
        raise CheckpointError(f"{where}: its network lacks {missing[0]} (another network?)")
    new = {}
    for key, value in own.items():
        src = given[key]
        if not src.is_floating_point():
            new[key] = value  # index buffers (glob, act): this team's own layout
        elif src.shape == value.shape:
            new[key] = src.to(value)
        elif src.ndim == 2 and src.shape[0] == value.shape[0] and src.shape[1] < value.shape[1]:
            wide = torch.zeros_like(value)
            wide[:, : src.shape[1]] = src
            new[key] = wide
        else:
            raise CheckpointError(f"{where}: {key} is {tuple(src.shape)}, here {tuple(value.shape)}")
    net.load_state_dict(new)
    return len(new)


def make_actor(net: nn.Module, n_actions: int) -> TensorDictSequential:
    """The Q-actor on the grouped keys: ``("agents", "observation")`` -> ``("agents", "action_value")``, then
    TorchRL's ``QValueModule``: ``("agents", "action")`` (argmax) and ``("agents", "chosen_action_value")``."""
    return TensorDictSequential(
        TensorDictModule(net, in_keys=[AGENT_KEYS["obs"]], out_keys=[AGENT_KEYS["value"]]),
        QValueModule(
            action_value_key=AGENT_KEYS["value"],
            out_keys=[AGENT_KEYS["action"], AGENT_KEYS["value"], ("agents", "chosen_action_value")],
            spec=Categorical(n_actions),
            action_space="categorical",
        ),
    )


def make_loss(
    actor,
    net: nn.Module,
    *,
    mixer: str,
    k: int,
    n_actions: int,
    state_dim: int,
    embed: int,
    loss_function,
    gamma: float,
    device,
):
    """QMixerLoss with a VDN or QMIX mixer (target networks by ``delay_value``), or for ``independent`` a DQNLoss
    on every agent's own transitions (``independent_batch``); both with their TD(0) estimator (n-step returns
    through ``steps_to_next_obs``)."""
    if mixer == "independent":
        spec = Categorical(n_actions)
        single = QValueActor(net, in_keys=["observation"], spec=spec, action_space="categorical")
        loss = DQNLoss(single, loss_function=loss_function, delay_value=True, double_dqn=False)
    else:
        if mixer == "vdn":
            module, in_keys = VDNMixer(n_agents=k, device=device), [("agents", "chosen_action_value")]
        else:
            module = QMixer(state_shape=(state_dim,), mixing_embed_dim=embed, n_agents=k, device=device)
            in_keys = [("agents", "chosen_action_value"), "state"]
        mixing = TensorDictModule(module, in_keys=in_keys, out_keys=["chosen_action_value"])
        loss = QMixerLoss(actor, mixing, loss_function=loss_function, delay_value=True, action_space="categorical")
    loss.make_value_estimator(gamma=gamma)
    return loss


def independent_batch(sample: TensorDict) -> TensorDict:
    """A team batch [B] as the B * K single-agent transitions of its agents, each with the team's reward and
    end flags (the independent DQNs' input)."""
    obs = sample.get(AGENT_KEYS["obs"])
    b, k = obs.shape[:2]

    def each(x):  # [B, ...] -> [B * K, ...], the team's value for every agent
        return x.repeat_interleave(k, 0)

    nxt = {key: each(sample.get(("next", key))) for key in ("reward", "done", "terminated")}
    out = TensorDict(
        observation=obs.flatten(0, 1),
        action=sample.get(AGENT_KEYS["action"]).flatten(0, 1),
        next=TensorDict(observation=sample.get(("next", *AGENT_KEYS["obs"])).flatten(0, 1), **nxt, batch_size=[b * k]),
        batch_size=[b * k],
    )
    if "steps_to_next_obs" in sample.keys():
        out["steps_to_next_obs"] = each(sample["steps_to_next_obs"])
    return out


class CompactTeamObservations(CompactObservations):
    """``CompactObservations`` on the team's keys: every agent's observation, now and next."""

    KEYS = (("agents", "observation"), ("next", "agents", "observation"))


def make_buffer(
    world: World, k: int, observation: str, size: int, batch_size: int, device, teammates: str = "ordered"
) -> ReplayBuffer:
    """Uniform replay over a ``LazyTensorStorage``; the agents' observations stored exactly and compactly (the 2D
    DQN's codec; the teammates' entries are stored as they are)."""
    dim = observation_size(world, k, observation, teammates)
    codec = ObservationCodec.for_observation(world, observation, dim).to(device)
    return ReplayBuffer(
        storage=LazyTensorStorage(size, device=device),
        sampler=RandomSampler(),
        batch_size=batch_size,
        transform=CompactTeamObservations(codec),
    )


class TeamQPolicy:
    """The greedy team of a shared Q-network: ``policy(team, state)`` -> actions [B, K] for a ``TeamState``
    (every agent argmax of its own Q, ties to the lowest action); for K = 1 also ``policy(world, state)`` ->
    [B] on the single-agent world, the same actions (team.md: K = 1 is that world). ``teammates`` "nearest":
    the network reads every team size (``plays``), and ``n_agents`` is the size it was trained for."""

    def __init__(self, net: nn.Module, observation: str, n_agents: int, teammates: str = "ordered"):
        self.net, self.observation, self.n_agents, self.teammates = net, observation, n_agents, teammates
        self.build = get_builder(observation)

    def plays(self, k: int) -> bool:
        """Whether this team's network acts in teams of ``k``: its own K, or any with the "nearest" teammates."""
        return self.teammates == "nearest" or k == self.n_agents

    def _single(self, world: World, state: State) -> torch.Tensor:
        if not self.plays(1):
            raise ValueError(f"a team of {self.n_agents} agents acts in a team world (give start_cells)")
        obs = self.build(world, state)  # then a team of one's teammates: none (all absent: zeros)
        obs = torch.nn.functional.pad(obs, (0, teammate_size(1, self.teammates)))
        return self.net(obs[:, None])[:, 0]

    @torch.no_grad()
    def q_values(self, world: TeamWorld | World, state: TeamState | State) -> torch.Tensor:
        """Q of every agent and action [B, K, A] for a ``TeamState`` (``world``: the ``TeamWorld`` it acts in, or
        its single-agent ``World``); [B, A] for a single-agent ``State`` when K = 1. Search at decision time
        (``deepcov.eval.search``) ranks joint actions by the sum over agents (VDN's team Q)."""
        world = world.world if isinstance(world, TeamWorld) else world
        if isinstance(state, State):
            return self._single(world, state)
        return self.net(observe(world, state, self.build, self.teammates))

    @torch.no_grad()
    def __call__(self, team, state) -> torch.Tensor:
        if isinstance(state, State):
            return self._single(team, state).argmax(-1)
        return self.q_values(team.world, state).argmax(-1)


class TeamValidation:
    """Greedy team episodes on fixed cases (objects [n, ...], start cells [n, K]), summarized as every learner's
    validation (``deepcov.eval.scoring.summarize``) against the joint optimum (``deepcov.sim.team_oracle``),
    solved the first time an episode of that case succeeds and then kept (``optimum``: -2 not solved yet)."""

    def __init__(self, world: World, objects: torch.Tensor, starts: torch.Tensor):
        self.world, self.objects, self.starts = world, objects, starts
        self.team = TeamWorld(world, starts.shape[1])
        self.optimum = torch.full((len(starts),), -2, dtype=torch.long)

    def __len__(self) -> int:
        return len(self.starts)

    def solve(self, idx) -> None:
        from deepcov.sim.team_oracle import joint_optimum

        for i in [int(i) for i in idx if self.optimum[int(i)] == -2]:
            self.optimum[i] = joint_optimum(self.world, self.objects[i], self.starts[i].tolist()).steps

    def run(self, policy) -> tuple[list[dict], dict]:
        from deepcov.eval.scoring import summarize

        state = self.team.reset(
            shapes=self.world.as_objects(self.objects), start_cells=self.starts.to(self.world.device)
        )
        with torch.no_grad():
            out = run_team(self.team, state, policy)
        results = [
            dict(steps=int(s), success=bool(ok), collisions=int(c), covered=int(v))
            for s, ok, c, v in zip(out["steps"], out["success"], out["collisions"], out["covered"], strict=True)
        ]
        self.solve([i for i, r in enumerate(results) if r["success"]])
        return results, summarize(results, self.optimum.tolist())

    def __call__(self, policy) -> dict:
        return self.run(policy)[1]
