"""What a Q-network can learn about visibility, supervised: each action's newly covered points from the observation.

    python configs/experiments/probes/gain_probe.py --observation points --network dueling --steps 4000
    python configs/experiments/probes/gain_probe.py --observation points --network point_set --steps 4000

The target is the ``rich`` observation's one-step look-ahead (the points each of the 45 actions would newly
cover, as counts; the auxiliary loss's target, ``loss.aux_gain_weight``) on states of random objects after 0-11
random actions. A network made as ``deepcov train`` makes it (``make_network``, inputs scaled for mlp and
dueling) is fitted by Adam on 65 536 training states and scored on 8 192 states of another seed: the mean
squared error and how often its argmax is an action of the largest gain, with the wall time per step. No
reinforcement learning: this separates "can the network represent the geometry" from "does TD learning find it".
"""

from __future__ import annotations

import argparse
import time

import torch

from deepcov.envs.torchrl_env import CoverageTorchRLEnv
from deepcov.learners.dqn.builders import make_network
from deepcov.sim.config import WorldConfig
from deepcov.sim.observations import get_builder
from deepcov.sim.world import World


def dataset(seed: int, n: int, observation: str) -> tuple[torch.Tensor, torch.Tensor]:
    """Observations [n, D] and gains [n, A] of states after 0-11 random actions (1 024 episodes at a time)."""
    world = World(WorldConfig(), "cpu", seed=seed)
    gen = torch.Generator().manual_seed(seed)
    env = CoverageTorchRLEnv(world, 1024, observation, gain=True)  # its ``gain`` is the target
    xs, ys = [], []
    for _ in range(n // 1024):
        state = world.reset(batch_size=1024)
        for _ in range(int(torch.randint(0, 12, (1,), generator=gen))):
            state = world.step(state, torch.randint(0, world.config.n_actions, (1024,), generator=gen)).state
        xs.append(get_builder(observation)(world, state))
        ys.append(env.gain(state))
    return torch.cat(xs), torch.cat(ys)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--observation", choices=["plain", "points"], default="points")
    p.add_argument("--network", choices=["mlp", "dueling", "point_set"], default="dueling")
    p.add_argument("--hidden", type=int, nargs="+", default=[256, 256])
    p.add_argument("--head", type=int, default=16, help="point_set's pair width")
    p.add_argument("--steps", type=int, default=4000)
    p.add_argument("--batch-size", type=int, default=512)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    x, y = dataset(0, 65536, args.observation)
    x_test, y_test = dataset(99, 8192, args.observation)
    torch.manual_seed(0)
    world = World(WorldConfig(), "cpu", seed=0)
    net = make_network(
        world, args.observation, args.network, args.hidden, args.head, normalize=args.network != "point_set"
    )
    optim = torch.optim.Adam(net.parameters(), lr=args.lr)
    best = y_test.max(1).values
    print(f"{args.observation} / {args.network}: test-target variance {y_test.var().item():.3f}")
    train_s = 0.0
    for step in range(1, args.steps + 1):
        t0 = time.perf_counter()
        idx = torch.randint(0, len(x), (args.batch_size,))
        loss = (net(x[idx]) - y[idx]).pow(2).mean()
        optim.zero_grad()
        loss.backward()
        optim.step()
        train_s += time.perf_counter() - t0
        if step % max(args.steps // 4, 1) == 0:
            with torch.no_grad():
                pred = net(x_test)
            mse = (pred - y_test).pow(2).mean().item()
            optimal = (y_test.gather(1, pred.argmax(1, keepdim=True)).squeeze(1) == best).float().mean().item()
            print(
                f"step {step}: test mse {mse:.3f}, argmax of largest gain {optimal:.3f}, "
                f"{1000 * train_s / step:.1f} ms per step ({train_s:.0f} s)",
                flush=True,
            )


if __name__ == "__main__":
    main()
