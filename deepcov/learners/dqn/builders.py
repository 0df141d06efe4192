"""Builders for the DQN (TorchRL's sota-implementations split): env, model, greedy policy.

``dqn.py`` reads as the algorithm; the pieces it assembles live here.
"""

from __future__ import annotations

import torch
from torch import nn
from torchrl.data import LazyTensorStorage, RandomSampler, ReplayBuffer
from torchrl.envs import RewardSum, TransformedEnv
from torchrl.modules import MLP, QValueActor
from torchrl.objectives import DQNLoss

from deepcov.envs.torchrl_env import CoverageTorchRLEnv
from deepcov.learners.dqn.replay import CompactObservations, ObservationCodec
from deepcov.sim.observations import get_builder, observation_bounds, observation_size, point_layout
from deepcov.sim.world import N_MOVES, State, World


def make_env(
    world: World, num_envs: int, observation: str, gain: bool = False, collision: bool = False
) -> TransformedEnv:
    """The batched TorchRL env with an ``episode_reward`` sum (for charts/episodic_return); ``gain``, ``collision``:
    it also emits that auxiliary loss's target (``CoverageTorchRLEnv``)."""
    return TransformedEnv(CoverageTorchRLEnv(world, num_envs, observation, gain, collision), RewardSum())


class DuelingHead(nn.Module):
    """Q = V + A - mean(A) over a shared MLP trunk (Wang et al., 2016). obs [B, D] -> Q [B, A].

    Auxiliary linear heads on the trunk, trained by their losses; Q does not read them, but shares the trunk they
    shape. ``gain_head``: ``predict_gain(obs)`` -> [B, A], the points each action newly covers;
    ``collision_head``: ``predict_collision(obs)`` -> logits [B, 9], whether each move walks into the object.

    ``collision_gate`` (with the collision head): Q reads it, Q(s, a) = V + A - mean(A) - g sigmoid(c_m(s)) for the
    move m of action a (actions are move * cameras + camera, world.md §4) and a learned g = exp(log g) > 0 (from 1;
    Adam moves log g, so g reaches a collision's scaled cost of about 10 in a few thousand steps): a collision the
    head predicts lowers every action of that move at once."""

    def __init__(
        self,
        in_features: int,
        n_actions: int,
        hidden: list[int],
        gain_head: bool = False,
        collision_head: bool = False,
        collision_gate: bool = False,
    ):
        super().__init__()
        self.trunk = MLP(
            in_features=in_features, out_features=hidden[-1], num_cells=hidden[:-1], activate_last_layer=True
        )
        self.value = nn.Linear(hidden[-1], 1)
        self.advantage = nn.Linear(hidden[-1], n_actions)
        self.gain = nn.Linear(hidden[-1], n_actions) if gain_head else None
        self.collision = nn.Linear(hidden[-1], N_MOVES) if collision_head or collision_gate else None
        if collision_gate:
            self.gate = nn.Parameter(torch.zeros(()))  # log g
            self.register_buffer("move_of_action", torch.arange(n_actions) // (n_actions // N_MOVES), persistent=False)
        else:
            self.gate = None

    def predict_gain(self, obs: torch.Tensor) -> torch.Tensor:
        return self.gain(self.trunk(obs))

    def predict_collision(self, obs: torch.Tensor) -> torch.Tensor:
        return self.collision(self.trunk(obs))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        h = self.trunk(obs)
        adv = self.advantage(h)
        q = self.value(h) + adv - adv.mean(-1, keepdim=True)
        if self.gate is None:
            return q
        blocked = torch.sigmoid(self.collision(h)).index_select(-1, self.move_of_action)  # [B, A]
        return q - self.gate.exp() * blocked


class ActionInNet(nn.Module):
    """Q(s, a) from shared weights: a state trunk, then one small head applied to every action.

    obs [B, D] -> Q [B, A]. The trunk reads the state-wide features ``glob`` [G] -> h [B, H];
    the head reads relu(U h + W x_a + e_a) for every action a, where x_a = ``obs[:, act[a]]`` [F]
    are the action's own features (its look-ahead gains, collision, distances) and e_a a
    learned embedding of a. What one action learns (more new points is better, a collision
    is costly) holds for all 45 at once.

    With the ``after`` observation's ``rel``, ``left`` and ``offset`` indices, x_a also holds
    the afterstate: every target still uncovered after a, relative to where a's move ends, and
    its distance there [3P] (products a linear layer could not form from the raw entries).
    """

    def __init__(self, layout: dict[str, torch.Tensor], hidden: list[int], head: int):
        super().__init__()
        for name, index in layout.items():
            self.register_buffer(name, index.clone())
        self.afterstate = "left" in layout
        n_actions, n_feat = layout["act"].shape
        # flat copies for index_select (several times faster than advanced indexing on CPU); not saved
        self.register_buffer("_act_flat", layout["act"].flatten().clone(), persistent=False)
        if self.afterstate:
            n_feat += 3 * layout["left"].shape[1]
            # one row per distinct move end (actions of a move share it) and each action's row
            ends, move_of = torch.unique(layout["offset"], dim=0, return_inverse=True)
            self.register_buffer("_end_flat", ends.flatten().clone(), persistent=False)
            self.register_buffer("_move_of", move_of.clone(), persistent=False)
            self.register_buffer("_rel_flat", layout["rel"].flatten().clone(), persistent=False)
            self.register_buffer("_left_flat", layout["left"].flatten().clone(), persistent=False)
        self.trunk = MLP(
            in_features=layout["glob"].numel(), out_features=hidden[-1], num_cells=hidden[:-1], activate_last_layer=True
        )
        self.state_in = nn.Linear(hidden[-1], head)
        self.action_in = nn.Linear(n_feat, head, bias=False)
        self.embedding = nn.Parameter(torch.zeros(n_actions, head))
        self.out = MLP(in_features=head, out_features=1, num_cells=[head])

    def action_features(self, obs: torch.Tensor) -> torch.Tensor:
        """x_a for every action [..., A, F]; with the afterstate, its last 3P columns are
        (p_k - d_a) / W then |p_k - d_a| / W for every point k still uncovered after a (0 otherwise).

        The offsets and distances are formed once per move end [..., M, P] and shared by that move's
        actions (the same values as forming them for each action)."""
        batch = obs.shape[:-1]
        n_actions = self.act.shape[0]
        x = obs.index_select(-1, self._act_flat).view(*batch, n_actions, -1)
        if not self.afterstate:
            return x
        p = self.rel.shape[0]
        rel = obs.index_select(-1, self._rel_flat).view(*batch, 1, p, 2)
        ends = obs.index_select(-1, self._end_flat).view(*batch, -1, 1, 2)
        offset = rel - ends  # [..., M, P, 2]
        dist = torch.linalg.vector_norm(offset, dim=-1)  # [..., M, P]
        per_move = torch.cat([offset.flatten(-2), dist], -1).index_select(-2, self._move_of)  # [..., A, 3P]
        left = obs.index_select(-1, self._left_flat).view(*batch, n_actions, p)
        mask = torch.cat([left.repeat_interleave(2, -1), left], -1)
        return torch.cat([x, per_move * mask], -1)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        h = self.state_in(self.trunk(obs[..., self.glob]))  # [..., head]
        z = torch.relu(h.unsqueeze(-2) + self.action_in(self.action_features(obs)) + self.embedding)  # [..., A, head]
        return self.out(z).squeeze(-1)


class PointSetNet(nn.Module):
    """Q(s, a) from generic layers that read the boundary points as a set (observations ``plain``, ``points``).

    obs [B, D] -> Q [B, A]. Nothing of the world is built in: point k is a token t_k formed from its
    coverage flag, its offset from the agent (``points`` only) and a learned embedding of k, together
    with the state-wide features g = MLP(position, camera, a, b, c); action a is a learned query e_a.
    Every (action, point) pair goes through one shared layer, relu(W relu(t_k + e_a)); the pairs of
    the points still uncovered are summed per action (the coverage mask of the input gates them);
    a head reads that sum with g and a second embedding of a. What the network learns about one
    point ("seen after this action") holds for all of them, and for every action.
    """

    def __init__(self, layout: dict[str, torch.Tensor], n_actions: int, hidden: list[int], head: int):
        super().__init__()
        for name, index in layout.items():
            self.register_buffer(name, index.clone())
        n_points, width = layout["covered"].numel(), hidden[-1]
        self.has_rel = "rel" in layout
        self.state = MLP(
            in_features=layout["glob"].numel(), out_features=width, num_cells=hidden[:-1], activate_last_layer=True
        )
        self.token_in = nn.Linear(1 + 2 * self.has_rel, width)
        self.token_state = nn.Linear(width, width, bias=False)
        # random, not zero: identical tokens would get identical gradients and never tell the points apart
        self.point_embedding = nn.Parameter(0.5 * torch.randn(n_points, width))
        self.token_out = nn.Linear(width, head)
        self.action_query = nn.Parameter(0.5 * torch.randn(n_actions, head))
        self.pair = nn.Linear(head, head)
        self.state_in = nn.Linear(width, head)
        self.sum_in = nn.Linear(head, head, bias=False)
        self.action_embedding = nn.Parameter(torch.zeros(n_actions, head))
        self.out = MLP(in_features=head, out_features=1, num_cells=[head])

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        g = self.state(obs[..., self.glob])  # [..., W]
        covered = obs[..., self.covered]  # [..., P]
        token = covered.unsqueeze(-1)
        if self.has_rel:
            token = torch.cat([token, obs[..., self.rel.flatten()].unflatten(-1, self.rel.shape)], -1)
        t = torch.relu(self.token_in(token) + self.token_state(g).unsqueeze(-2) + self.point_embedding)
        t = self.token_out(t)  # [..., P, head]
        pairs = torch.relu(self.pair(torch.relu(t.unsqueeze(-3) + self.action_query.unsqueeze(-2))))  # [.., A, P, head]
        open_pairs = (pairs * (1 - covered)[..., None, :, None]).sum(-2)  # [..., A, head]
        z = torch.relu(self.state_in(g).unsqueeze(-2) + self.sum_in(open_pairs) + self.action_embedding)
        return self.out(z).squeeze(-1)


class BoundsScaling(nn.Module):
    """A fixed affine map of every input from its known (low, high) to [-1, 1]; no learned weights."""

    def __init__(self, low: torch.Tensor, high: torch.Tensor):
        super().__init__()
        self.register_buffer("centre", (high + low) / 2)
        self.register_buffer("half_width", ((high - low) / 2).clamp_min(1e-6))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return (obs - self.centre) / self.half_width


def make_network(
    world: World,
    observation: str,
    network: str,
    hidden: list[int],
    head: int,
    normalize: bool = False,
    gain_head: bool = False,
    collision_head: bool = False,
    collision_gate: bool = False,
) -> nn.Module:
    """The Q-network obs [B, D] -> Q [B, A]: ``mlp``, ``dueling`` (V + A over an MLP trunk), ``action_in``
    (per-action features of the look-ahead observations) or ``point_set`` (the points of ``plain``/``points`` as a set).

    ``normalize`` (mlp and dueling) first maps each input from ``observation_bounds`` to [-1, 1];
    ``gain_head``, ``collision_head`` (dueling) add those auxiliary heads (``predict_gain``, ``predict_collision``);
    ``collision_gate`` (dueling) lets Q read the collision head (``DuelingHead``)."""
    n_actions = world.config.n_actions
    if network == "point_set":
        layout = {name: index.to(world.device) for name, index in point_layout(world.config, observation).items()}
        return PointSetNet(layout, n_actions, hidden, head)
    if network == "action_in":
        builder = get_builder(observation)
        if not hasattr(builder, "layout"):
            raise ValueError(f"network action_in needs per-action features; observation {observation!r} has none")
        layout = {name: index.to(world.device) for name, index in builder.layout(world).items()}
        return ActionInNet(layout, hidden, head)
    in_features = observation_size(world, observation)
    if network == "dueling":
        net = DuelingHead(in_features, n_actions, hidden, gain_head, collision_head, collision_gate)
    else:
        net = MLP(in_features=in_features, out_features=n_actions, num_cells=hidden)
    if not normalize:
        return net
    low, high = observation_bounds(world, observation)
    return nn.Sequential(BoundsScaling(low.to(world.device), high.to(world.device)), net)


def predict_gain(net: nn.Module, obs: torch.Tensor) -> torch.Tensor:
    """The gain head's prediction [B, A] of a dueling network made with ``gain_head`` (scaled or not)."""
    dueling, obs = _dueling_input(net, obs)
    return dueling.predict_gain(obs)


def predict_collision(net: nn.Module, obs: torch.Tensor) -> torch.Tensor:
    """The collision head's logits [B, 9] of a dueling network made with ``collision_head`` (scaled or not)."""
    dueling, obs = _dueling_input(net, obs)
    return dueling.predict_collision(obs)


def _dueling_input(net: nn.Module, obs: torch.Tensor) -> tuple[DuelingHead, torch.Tensor]:
    if isinstance(net, nn.Sequential):  # BoundsScaling, then the dueling network
        return net[1], net[0](obs)
    return net, obs


def make_actor(net: nn.Module, env: TransformedEnv) -> QValueActor:
    """QValueActor over ``net``: reads ``observation``, writes ``action`` (argmax) and ``action_value``."""
    return QValueActor(net, in_keys=["observation"], spec=env.action_spec_unbatched)


def make_loss(actor: QValueActor, env, loss_function: str, gamma: float, double_dqn: bool) -> DQNLoss:
    """TorchRL's DQNLoss with a target network (``delay_value``), double DQN or not, and its TD(0) estimator."""
    spec = env.action_spec_unbatched
    loss = DQNLoss(actor, loss_function=loss_function, delay_value=True, double_dqn=double_dqn, action_space=spec)
    loss.make_value_estimator(gamma=gamma)
    return loss


def make_buffer(world: World, env, size: int, batch_size: int, device) -> ReplayBuffer:
    """Uniform replay over a ``LazyTensorStorage`` whose observations are stored compactly and exactly
    (``deepcov.learners.dqn.replay``: 789 instead of 5 991 bytes per ``after`` transition)."""
    base = env.base_env
    dim = env.observation_spec["observation"].shape[-1]
    codec = ObservationCodec.for_observation(world, base.observation_kind, dim).to(device)
    return ReplayBuffer(
        storage=LazyTensorStorage(size, device=device),
        sampler=RandomSampler(),
        batch_size=batch_size,
        transform=CompactObservations(codec),
    )


class GreedyQPolicy:
    """The greedy policy of a Q-network: ``policy(world, state) -> actions [B]`` (argmax Q, ties to the lowest
    action); ``q_values`` are the Q-values it acts on, for search at decision time (``deepcov.eval.search``)."""

    def __init__(self, net: nn.Module, observation: str):
        self.net = net
        self.observation = observation
        self.build = get_builder(observation)

    @torch.no_grad()
    def q_values(self, world: World, state: State) -> torch.Tensor:
        """Q(state, a) for every action: [B, A] float."""
        return self.net(self.build(world, state))

    @torch.no_grad()
    def __call__(self, world: World, state: State) -> torch.Tensor:
        return self.q_values(world, state).argmax(-1)
