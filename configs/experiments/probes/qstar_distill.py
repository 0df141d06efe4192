"""How near the optimum a Q-network of the plain (or points) observation acts when taught the oracle's exact Q*.

    python configs/experiments/probes/qstar_distill.py --target policy --observation plain --minutes 20 \
        --out runs/distill/plain.pt
    deepcov compare --cases heldout --dqn runs/distill/plain.pt
    deepcov stats runs/distill/plain_s0.pt runs/distill/plain_s1.pt runs/distill/plain_s2.pt   # over seeds

No reinforcement learning: an upper bound on what the DQN's network (``make_network`` with a config's model
settings, ``configs/experiments/dqn_plain.yaml`` by default) can represent and act on. Each round draws fresh
random objects, solves the oracle for them (``deepcov.learners.dqn.expert.OracleTables``: the fewest steps
D[cell, coverage mask]), plays episodes on them and labels every visited state with Q*(s, a) for all 45 actions
(``deepcov.learners.dqn.expert.state_q_values``, world.md §7 with gamma = 1: -w1 (1 + D[c', m']) - w2 collided
+ w3 |targets not yet covered|). The first round's
episodes follow the oracle, later ones the network itself (DAgger: the states the network's own mistakes lead to),
each with a fraction ``--eps`` of random actions. The network is fitted to all labelled states so far, ``--target
q``: by a Huber loss on reward_scale * Q* (its outputs are Q-values, as a DQN's); ``--target policy``: by
cross-entropy onto the optimal actions (uniform over the actions of largest Q*; behaviour cloning, its outputs are
logits whose argmax is the policy). Q* tells a one-step loss from the optimum by 0.1 after the reward scale, so
``q`` needs Q-values accurate to a few hundredths; ``policy`` asks only for the ranking. After each round its greedy
policy is scored on the training run's validation cases (the config's ``val_seed``), and the best weights are
written as a DQN checkpoint (the config's settings, the fitted weights) that ``deepcov compare`` and ``deepcov
evaluate`` read like any other.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from deepcov.eval.scoring import Validation, better
from deepcov.learners import validate_run_config
from deepcov.learners.dqn.builders import GreedyQPolicy, make_network
from deepcov.learners.dqn.expert import OracleTables, optimal_actions, play
from deepcov.runs import shipped
from deepcov.runs.checkpoints import CHECKPOINT_FORMAT, atomic_save
from deepcov.sim.cases import validation_set
from deepcov.sim.world import World
from deepcov.util.settings import read_mapping

DEFAULT_CONFIG = shipped.CONFIG_DIR / "experiments" / "dqn_plain.yaml"  # found from any directory


def fit_loss(target: str, pred: torch.Tensor, q_star: torch.Tensor, reward_scale: float) -> torch.Tensor:
    """The loss of network outputs ``pred`` [B, A] against Q* [B, A] (reward units) for ``--target``."""
    if target == "q":
        return torch.nn.functional.smooth_l1_loss(pred, q_star * reward_scale)
    optimal = optimal_actions(q_star).to(pred.dtype)
    return -(pred.log_softmax(1) * optimal / optimal.sum(1, keepdim=True)).sum(1).mean()


def checkpoint(config_data: dict, net, target: str, rounds: int, states: int, summary: dict) -> dict:
    """A DQN checkpoint of the fitted weights that ``deepcov compare`` / ``evaluate`` load like a trained one."""
    return dict(
        learner="dqn",
        config=config_data,
        format=CHECKPOINT_FORMAT,
        model=net.state_dict(),
        frames=0,
        history=[],
        validation=summary,
        distilled=dict(target=target, rounds=rounds, states=states),
    )


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--config", default=str(DEFAULT_CONFIG), help="a DQN config: its world, observation, model (dqn_plain)"
    )
    p.add_argument("--observation", help="override the config's observation (plain or points)")
    p.add_argument("--hidden", type=int, nargs="+", help="override the config's hidden sizes")
    p.add_argument("--target", choices=["q", "policy"], default="policy", help="fit Q* or its optimal actions")
    p.add_argument("--minutes", type=float, default=20.0, help="wall-clock budget")
    p.add_argument("--objects", type=int, default=256, help="fresh random objects per round")
    p.add_argument("--episodes", type=int, default=1024, help="episodes per round")
    p.add_argument("--steps", type=int, default=3000, help="gradient steps per round")
    p.add_argument("--horizon", type=int, default=40, help="steps per episode at most while playing")
    p.add_argument("--eps", type=float, default=0.2, help="fraction of random actions while playing")
    p.add_argument("--val-cases", type=int, help="validation cases (default: the config's val_cases)")
    p.add_argument("--batch-size", type=int, default=512)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", type=Path, required=True, help="the checkpoint to write")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    data = read_mapping(args.config)
    if args.observation:
        data["settings"]["env"]["observation"] = args.observation
    if args.hidden:
        data["settings"]["model"]["hidden"] = args.hidden
    config = validate_run_config(data, args.config)
    s = config.settings
    world = World(config.world, "cpu", seed=args.seed)
    net = make_network(world, s.env.observation, s.model.network, s.model.hidden, s.model.head, s.model.normalize)
    optim = torch.optim.Adam(net.parameters(), lr=args.lr)
    val_world = World(config.world, "cpu", seed=0)
    validation = Validation(
        val_world, validation_set(val_world, args.val_cases or s.logger.val_cases, s.logger.val_seed)
    )
    policy = GreedyQPolicy(net, s.env.observation)
    gen = torch.Generator().manual_seed(args.seed)
    xs, ys, best, rounds = [], [], None, 0
    start = time.perf_counter()
    print(f"{s.env.observation} / {s.model.network} {s.model.hidden}: {args.minutes} minutes")
    while rounds == 0 or time.perf_counter() - start < args.minutes * 60:  # at least one round
        rounds += 1
        tables = OracleTables(world, world.sample_shapes(args.objects))
        x, y = play(
            world,
            tables,
            None if rounds == 1 else net.eval(),
            s.env.observation,
            args.episodes,
            args.eps,
            args.horizon,
            gen,
        )
        xs.append(x)
        ys.append(y)
        x_all, y_all = torch.cat(xs), torch.cat(ys)
        net.train()
        for _ in range(args.steps):
            idx = torch.randint(0, len(x_all), (args.batch_size,))
            pred = net(x_all[idx])
            loss = fit_loss(args.target, pred, y_all[idx], s.loss.reward_scale)
            optim.zero_grad()
            loss.backward()
            optim.step()
        with torch.no_grad():
            agree = (y.gather(1, net(x).argmax(1, keepdim=True)).squeeze(1) == y.amax(1)).float().mean().item()
        net.eval()
        summary = validation(policy)
        kept = better(summary, best)  # the training loop's rule: success first, then the ratio
        if kept:
            best = summary
            atomic_save(
                checkpoint(config.model_dump(mode="json"), net, args.target, rounds, len(x_all), summary), args.out
            )
        ratio = summary["ratio_to_optimal"]
        print(
            f"round {rounds} ({time.perf_counter() - start:.0f} s): {len(x_all)} states, loss {loss.item():.4f}, "
            f"optimal action on this round's states {agree:.3f}; validation success {summary['success_rate']:.3f}, "
            f"ratio {'-' if ratio is None else f'{ratio:.3f}'}{' (kept)' if kept else ''}",
            flush=True,
        )


if __name__ == "__main__":
    main()
