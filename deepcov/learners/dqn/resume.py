"""Checkpoints of a DQN run and resuming from them, exactly.

A periodic checkpoint holds the learner's modules (``learner_state``) and, for a run resumed from
it to go on as if never stopped, the run's state (``run_state``): the episodes in flight, the n-step
window, the target-update counter, the validation world's generator and the expert's labelled states.

TorchRL 0.15 has no public way to save or restore a ``Collector``'s next-step input or a
``MultiStepTransform``'s window, so this module, and only this module, reads and writes their private
``_carrier`` and ``_buffer`` (tests/learners/test_dqn.py and tests/cli/test_reliability.py check that
a resumed run ends bit-identical to the uninterrupted one, so a TorchRL change that moves them fails there).
"""

from __future__ import annotations

import torch

from deepcov.runs.checkpoints import CheckpointError, load_state
from deepcov.sim.world import World


def learner_state(net, loss, optim, egreedy, world) -> dict:
    """The checkpoint's learner parts (the loop adds the header, frames, history and best weights)."""
    return dict(
        model=net.state_dict(),
        loss=loss.state_dict(),
        optimizer=optim.state_dict(),
        egreedy=egreedy.state_dict(),
        rng=dict(torch=torch.get_rng_state(), world=world.generator.get_state()),
    )


def run_state(env, collector, multistep, target, val_world, demos, with_states: bool) -> dict:
    """What a periodic checkpoint needs beyond the learner's modules for a resumed run to continue exactly:
    the episodes in flight (the world's state and the collector's carrier, the next step's input), the n-step
    window, the target network's update counter, the validation world's generator and, ``with_states`` (as the
    replay buffer, ``buffer.checkpoint_buffer``), the states a network played for the oracle to label."""
    window = None if multistep is None else multistep._buffer  # torchrl keeps the last n steps there
    return dict(
        episodes={k: v.clone() for k, v in vars(env.base_env.state).items()},
        carrier=collector._carrier.to_dict(),  # torchrl's Collector keeps the next step's input there
        window=None if window is None else dict(data=window.to_dict(), batch_size=list(window.batch_size)),
        target_counter=getattr(target, "counter", 0),  # HardUpdate's steps since its last copy
        val_world_rng=val_world.generator.get_state(),
        demonstrations=None if demos is None else demos.state_dict(states=with_states),
    )


def restore(data: dict, net, loss, optim, egreedy, buffer=None) -> None:
    """Load a periodic checkpoint into the learner's modules (and ``buffer`` where it holds one); CheckpointError
    (one line) where a part does not fit."""
    for part, module in (("model", net), ("loss", loss), ("optimizer", optim), ("egreedy", egreedy)):
        load_state(module, data.get(part), part)
    if buffer is not None and "buffer" in data:
        load_state(buffer, data["buffer"], "replay buffer")


def continue_run(data: dict, world: World, env, collector, multistep, target, val_world, demos) -> None:
    """After the collector is built (its first reset draws from the generators): the generators' states and,
    where the checkpoint holds them, the episodes in flight, so the run goes on as if never stopped."""
    from tensordict import TensorDict

    try:
        torch.set_rng_state(data["rng"]["torch"])
        world.generator.set_state(data["rng"]["world"])
        state = data.get("run_state")
        if state is None:  # a checkpoint without it: the env starts fresh episodes
            return
        device = world.device
        kind = type(env.base_env.state)  # State, or the continuous world's ContinuousState
        env.base_env.state = kind(**{k: v.to(device) for k, v in state["episodes"].items()})
        carrier = collector._carrier
        collector._carrier = TensorDict(state["carrier"], batch_size=carrier.batch_size, device=carrier.device)
        if multistep is not None and state["window"] is not None:
            window = state["window"]
            multistep._buffer = TensorDict(window["data"], batch_size=window["batch_size"], device=device)
        if hasattr(target, "counter"):
            target.counter = int(state["target_counter"])
        val_world.generator.set_state(state["val_world_rng"])
        if demos is not None and state.get("demonstrations") is not None:
            demos.load_state_dict(state["demonstrations"])
    except (KeyError, TypeError, ValueError, RuntimeError) as err:
        raise CheckpointError(f"its run state does not fit this run ({type(err).__name__}: {err})") from None
