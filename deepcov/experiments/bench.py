"""Throughput of the batched world against a per-environment numpy implementation.

Three loops, each timed after a warm-up, on the same device and thread count:

- random shapes: ``World(WorldConfig())`` stepped with uniform random actions, finished
  environments re-drawn by a masked reset (``st = world.step(s, a); s = world.reset(st.state,
  st.done)``), so object generation and tracing are both in the figure;
- fixed object: the same loop on ``WorldConfig(shapes=[(8, 8, 2)])``, where stepping is a lookup
  in the cached (cell, camera) visibility table (world.md §7);
- numpy reference: ``deepcov/experiments/numpy_world.py``, one Python object per environment.

The episode clocks of the batched loops start staggered over the 100-step horizon, so resets
are spread over the steps as in a long run rather than all falling on one step.
A figure is environment steps per second: batch size x timed steps / seconds. Each measurement
is repeated (``repeats``, one warm-up before the first): the report gives the median and, under
``spread``, every run's figure with their minimum and maximum, since timings on shared machines move
between runs.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import torch

from deepcov.experiments import numpy_world
from deepcov.sim.config import WorldConfig
from deepcov.sim.world import World

FIXED_SHAPE = (8.0, 8.0, 2.0)  # world.md §8: the paper's single object


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def world_steps_per_second(
    world: World,
    batch_size: int,
    steps: int,
    warmup: int,
    seed: int = 0,
    progress: Callable[[int], None] | None = None,
    resets: bool = True,
) -> float:
    """Environment steps per second of ``world`` at ``batch_size`` over ``steps`` timed steps.

    Random actions [B] from a seeded generator; with ``resets`` every step is followed by a
    masked reset of the finished environments (without, finished environments keep stepping,
    which times ``World.step`` alone). ``warmup`` untimed steps come first.
    """
    gen = torch.Generator(device=world.device).manual_seed(seed)
    n_actions = world.config.n_actions
    state = world.reset(batch_size=batch_size)
    t0 = torch.randint(world.config.max_steps, (batch_size,), generator=gen, device=world.device)
    state = state.replace(t=t0)

    def advance(state):
        action = torch.randint(n_actions, (batch_size,), generator=gen, device=world.device)
        st = world.step(state, action)
        return world.reset(st.state, st.done) if resets else st.state

    for _ in range(warmup):
        state = advance(state)
    _sync(world.device)
    start = time.perf_counter()
    for _ in range(steps):
        state = advance(state)
        if progress is not None:
            progress(1)
    _sync(world.device)
    return batch_size * steps / (time.perf_counter() - start)


def default_steps(batch_size: int) -> int:
    """Timed steps at one batch size when none are given: about 2**20 environment steps, 20 to 500 steps."""
    return min(500, max(20, (1 << 20) // batch_size))


def run_bench(
    batch_sizes: list[int],
    device: str = "cpu",
    steps: int | None = None,
    numpy_steps: int = 3000,
    numpy_envs: int = 64,
    fixed_only: bool = False,
    compile: bool = False,
    seed: int = 0,
    progress: Callable[[int], None] | None = None,
    repeats: int = 3,
) -> dict:
    """Run the benchmark; returns the JSON report of ``deepcov bench``.

    Keys: ``env_steps_per_s`` {batch size (str): steps/s} for random shapes (for the fixed
    object when ``fixed_only``), ``fixed_env_steps_per_s`` (same form),
    ``fixed_step_only_env_steps_per_s`` (the fixed object's ``World.step`` alone, no resets), ``numpy_env_steps_per_s``
    (one number: the reference does not batch), ``speedup_vs_numpy`` {batch size: random-shape
    torch / numpy}, ``steps`` {batch size: timed steps} (``steps``, or ``default_steps``), and
    ``objects``, ``device``, ``threads``, ``torch``, ``numpy_steps``.
    With ``fixed_only`` the random-shape loop and the numpy reference are skipped; ``compile``
    builds the worlds with a ``torch.compile``d tracer (reported as ``compiled``). Every figure is
    the median of ``repeats`` runs; ``spread`` {key: {batch size: {"runs", "min", "max"}}} (for the
    numpy reference {"runs", "min", "max"}) holds them all, and ``repeats`` their number.
    """
    if repeats < 1:
        raise ValueError(f"repeats must be at least 1, got {repeats}")
    dev = torch.device(device)
    plan = {b: steps or default_steps(b) for b in batch_sizes}  # timed steps per batch size
    spread: dict = {}

    def rates(key, world, resets=True):
        out = {}
        for b, n in plan.items():
            runs = [
                world_steps_per_second(world, b, n, max(2, n // 10) if r == 0 else 0, seed + r, progress, resets)
                for r in range(repeats)
            ]
            spread.setdefault(key, {})[str(b)] = _spread(runs)
            out[str(b)] = spread[key][str(b)]["median"]
        return out

    fixed_world = World(WorldConfig(shapes=[FIXED_SHAPE]), device=dev, seed=seed)
    fixed = rates("fixed_env_steps_per_s", fixed_world)
    step_only = rates("fixed_step_only_env_steps_per_s", fixed_world, resets=False)
    report = {"objects": "fixed" if fixed_only else "random", "fixed_step_only_env_steps_per_s": step_only}
    if fixed_only:
        report.update(env_steps_per_s=fixed, fixed_env_steps_per_s=fixed)
    else:
        rand = rates("env_steps_per_s", World(WorldConfig(), device=dev, seed=seed, compile=compile))
        numpy_rate = None
        if numpy_steps > 0:
            runs = [numpy_world.steps_per_second(numpy_envs, numpy_steps, seed + r, progress) for r in range(repeats)]
            spread["numpy_env_steps_per_s"] = _spread(runs)
            numpy_rate = spread["numpy_env_steps_per_s"]["median"]
        report.update(
            env_steps_per_s=rand,
            fixed_env_steps_per_s=fixed,
            numpy_env_steps_per_s=numpy_rate,
            speedup_vs_numpy={b: (r / numpy_rate if numpy_rate else None) for b, r in rand.items()},
        )
    name = torch.cuda.get_device_name(dev) if dev.type == "cuda" else "cpu"
    report.update(
        device=name,
        compiled=compile,
        threads=torch.get_num_threads(),
        torch=torch.__version__,
        steps={str(b): n for b, n in plan.items()},
        numpy_steps=numpy_steps,
        repeats=repeats,
        spread=spread,
    )
    return report


def _spread(runs: list[float]) -> dict:
    ordered = sorted(runs)
    mid = len(ordered) // 2
    median = ordered[mid] if len(ordered) % 2 else (ordered[mid - 1] + ordered[mid]) / 2
    return {"median": median, "min": ordered[0], "max": ordered[-1], "runs": runs}


def total_progress(
    batch_sizes: list[int], steps: int | None, numpy_steps: int, fixed_only: bool, repeats: int = 3
) -> int:
    """The number of ``progress`` units ``run_bench`` reports, for a progress bar's total."""
    loops = 2 if fixed_only else 3
    timed = sum(steps or default_steps(b) for b in batch_sizes)
    return repeats * (loops * timed + (0 if fixed_only else numpy_steps // 256 * 256))


def _with_spread(s: dict) -> str:
    """``median ±p%``: p is half the range between the slowest and the fastest run, over the median."""
    return f"{s['median']:,.0f} ±{50 * (s['max'] - s['min']) / s['median']:.0f}%"


def format_table(report: dict) -> str:
    """The report as a plain-text table (batch size, random and fixed steps/s with their spread, ratio to numpy)."""
    compiled = ", compiled tracer" if report["compiled"] else ""
    lines = [f"device {report['device']}, {report['threads']} threads, torch {report['torch']}{compiled}"]
    spread = report["spread"]
    fixed_only = report["objects"] == "fixed"
    fixed_cols = f"{'fixed (8,8,2) steps/s':>24}  {'fixed, step only':>24}"
    head = f"{'batch':>7}  {fixed_cols}"
    if not fixed_only:
        head = f"{'batch':>7}  {'random steps/s':>22}  {fixed_cols}  {'x numpy':>8}"
    lines.append(head)
    for b in report["fixed_env_steps_per_s"]:
        fixed = spread["fixed_env_steps_per_s"][b]
        fixed_cols = f"{_with_spread(fixed):>24}  {_with_spread(spread['fixed_step_only_env_steps_per_s'][b]):>24}"
        if fixed_only:
            lines.append(f"{b:>7}  {fixed_cols}")
            continue
        ratio = report["speedup_vs_numpy"][b]
        ratio = f"{ratio:>8.1f}" if ratio is not None else f"{'n/a':>8}"
        lines.append(f"{b:>7}  {_with_spread(spread['env_steps_per_s'][b]):>22}  {fixed_cols}  {ratio}")
    if not fixed_only:
        rate = report["numpy_env_steps_per_s"]
        lines.append(
            f"numpy reference (one object per environment): {_with_spread(spread['numpy_env_steps_per_s'])} steps/s"
            if rate
            else "numpy reference: not run (--numpy-steps 0)"
        )
    lines.append(f"median of {report['repeats']} runs each; ±: half the range between the slowest and the fastest run")
    return "\n".join(lines)
