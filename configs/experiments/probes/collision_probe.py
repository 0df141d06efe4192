"""Does the collision head know where the greedy policy walks into the object? (``loss.aux_collision_weight``)

    python configs/experiments/probes/collision_probe.py runs/plain_col_s0/checkpoint.pt \
        runs/plain_col_s1/checkpoint.pt

For each checkpoint (a dueling DQN trained with the collision head), the greedy policy plays one episode per case
of ``--cases`` (a cases file or shipped name; default ``heldout``, ``deepcov/cases/heldout.json``), and at every
state it visits the head's prediction for each of the 9 moves (logit > 0: "collides") is set against the world's
answer. Printed per checkpoint: the head's
error rate over all (state, move) pairs, its miss rate on the moves that do collide, and, of the steps where the
greedy action walked into the object, the share the head had called. A collision the head calls and Q still
chooses is a fault of the Q head's reading, not of what the trunk knows; one it misses is a fault of what the
trunk knows.
"""

from __future__ import annotations

import argparse

import torch

from deepcov.eval.scoring import evaluation_world
from deepcov.learners import checkpoint_config, policy_for_checkpoint
from deepcov.learners.dqn.builders import predict_collision
from deepcov.runs import shipped
from deepcov.runs.checkpoints import load_checkpoint
from deepcov.sim.cases import parse_cases


@torch.no_grad()
def probe(path: str, shapes: torch.Tensor, cells: torch.Tensor) -> dict:
    data = load_checkpoint(shipped.resolve_checkpoint(path))
    config = checkpoint_config(data)
    if not config.settings.loss.aux_collision_weight:
        raise SystemExit(f"collision_probe: {path} was trained without the collision head")
    world = evaluation_world(config.world)
    policy = policy_for_checkpoint(data, world)
    state = world.reset(shapes=world.as_objects(shapes), start_cell=cells)
    alive = torch.ones(len(cells), dtype=torch.bool)
    counts = torch.zeros(6, dtype=torch.long)
    for _ in range(world.config.max_steps):
        obs = policy.build(world, state)
        truth = world.grid_moves(state.free, state.cell[:, None])[0][:, 0]  # [B, 9]
        action = policy.net(obs).argmax(-1)
        counts += tally(truth, predict_collision(policy.net, obs) > 0, action // world.config.n_cameras, alive)
        step = world.step(state, action)
        state, alive = step.state, alive & ~step.done
        if not alive.any():
            break
    return rates(counts)


def tally(truth: torch.Tensor, guess: torch.Tensor, move: torch.Tensor, alive: torch.Tensor) -> torch.Tensor:
    """Counts at one step of the episodes still ``alive`` [B]: (wrong pairs, pairs, missed colliding moves,
    colliding moves, greedy moves that collide, of them called by the head). truth, guess bool [B, 9]; move [B]."""
    truth, guess, move = truth[alive], guess[alive], move[alive]
    walked = truth.gather(1, move[:, None]).squeeze(1)
    called = walked & guess.gather(1, move[:, None]).squeeze(1)
    parts = [truth != guess, torch.ones_like(truth), truth & ~guess, truth, walked, called]
    return torch.stack([p.sum() for p in parts]).long()


def rates(counts: torch.Tensor) -> dict:
    wrong, pairs, missed, colliding, chosen, called = counts.tolist()
    return dict(
        error=wrong / max(pairs, 1),
        miss=missed / max(colliding, 1),
        greedy_collisions=chosen,
        called=called / max(chosen, 1),
    )


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("checkpoints", nargs="+")
    p.add_argument("--cases", default="heldout", help="cases file or shipped name (default heldout)")
    args = p.parse_args(argv)
    shapes, cells = parse_cases(shipped.resolve_cases(args.cases))  # checked by the world at reset
    for path in args.checkpoints:
        r = probe(path, shapes, cells)
        print(
            f"{path}: head error {r['error']:.4f} of (state, move) pairs, misses {r['miss']:.3f} of colliding moves; "
            f"greedy collisions {r['greedy_collisions']}, of which the head called {r['called']:.3f}"
        )


if __name__ == "__main__":
    main()
