"""The actor and critic modules of the continuous-action learners, built as TorchRL's SAC and TD3 examples build them.

- SAC's actor: an MLP to (loc, scale) and a ``TanhNormal`` inside the action box (``ProbabilisticActor``); acting
  samples it, ``ExplorationType.DETERMINISTIC`` takes its mean through the tanh;
- TD3's actor: an MLP and a ``TanhModule`` into the box, deterministic; acting adds ``AdditiveGaussianModule`` noise;
- the critic: Q(observation, action), an MLP over both (``ValueOperator``); the losses copy it into two.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from tensordict.nn import InteractionType, NormalParamExtractor, TensorDictModule, TensorDictSequential
from torchrl.envs import ExplorationType, set_exploration_type
from torchrl.modules import MLP, ProbabilisticActor, TanhModule, TanhNormal, ValueOperator


def make_actor(algorithm: str, obs_dim: int, spec, hidden: list[int]):
    """The actor of ``algorithm`` ("sac" or "td3") over observations [.., obs_dim] into ``spec``'s box."""
    dims = spec.shape[-1]
    if algorithm == "sac":
        net = torch.nn.Sequential(
            MLP(in_features=obs_dim, out_features=2 * dims, num_cells=hidden, activation_class=torch.nn.ReLU),
            NormalParamExtractor(scale_mapping="biased_softplus_1.0", scale_lb=1e-4),
        )
        module = TensorDictModule(net, in_keys=["observation"], out_keys=["loc", "scale"])
        return ProbabilisticActor(
            module,
            in_keys=["loc", "scale"],
            spec=spec,
            distribution_class=TanhNormal,
            distribution_kwargs={"low": spec.space.low, "high": spec.space.high, "tanh_loc": False},
            default_interaction_type=InteractionType.RANDOM,
            return_log_prob=False,
        )
    net = MLP(in_features=obs_dim, out_features=dims, num_cells=hidden, activation_class=torch.nn.ReLU)
    return TensorDictSequential(
        TensorDictModule(net, in_keys=["observation"], out_keys=["param"]),
        TanhModule(in_keys=["param"], out_keys=["action"], spec=spec),
    )


def make_critic(obs_dim: int, action_dim: int, hidden: list[int]) -> ValueOperator:
    """Q(observation, action) -> ``state_action_value`` [.., 1]."""
    net = MLP(in_features=obs_dim + action_dim, out_features=1, num_cells=hidden, activation_class=torch.nn.ReLU)
    return ValueOperator(net, in_keys=["observation", "action"])


def deterministic_action(actor, observation: torch.Tensor) -> torch.Tensor:
    """The actor's deterministic action [B, 3] in the unit box (SAC: the mean through the tanh), differentiable."""
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        return actor(TensorDict(observation=observation, batch_size=observation.shape[:1]))["action"]
