"""Speed of the DQN learner, the first configuration beside the fast ones, measured in one run.

    python benchmarks/dqn_speed.py                          # the full run: about 15 minutes on 2 quiet CPU cores
    python benchmarks/dqn_speed.py --seconds 60 --rounds 1 --collector-seconds 0 --sequential   # about 6 minutes
    python benchmarks/dqn_speed.py --devices cpu,cuda       # CUDA too (the default where a GPU is present)
    python benchmarks/dqn_speed.py --skip-training --json out.json

For each device it prints
1. the machine: matmul GFLOP/s (float32, 2048 x 2048, the configs' thread count) and the load averages;
2. for each configuration, interleaved over ``--rounds`` rounds (medians): collection frames/s
   (the collector with the ε-greedy policy, no learning), the gradient step's samples/s (sample,
   DQNLoss forward and backward, clip, Adam, target update), its FLOPs per sample (matmuls of
   the forward and backward passes, ``torch.utils.flop_counter``) and so how close it runs to the
   machine's matmul rate, and the replay memory per transition and at the config's buffer size;
3. ``deepcov train CONFIG --run-dir DIR --time-limit SECONDS`` for both configurations and the fast one
   with the oracle's demonstrations (``configs/dqn_fast_expert.yaml``, 2 threads) at once (so on a shared
   machine all see the same load; ``--sequential``: one after the other, each with the machine to
   itself, which is how the README's numbers are measured), each run's overall, collection and
   learning frames/s (TensorBoard ``charts/*``), and every
   periodic checkpoint scored on the held-out cases as ``deepcov curve RUN_DIR`` scores them
   (``deepcov/cases/heldout.json``, never the validation seed): the training time at which the weights
   first reach at least 99 % success and at most 1.15x (then 1.05x) the oracle's optimum
   (``ratio_to_optimal``, docs/metrics.md), and the final ``checkpoint.pt`` (best-validated weights)
   scored the same way. ``--out-dir DIR`` keeps the runs, for ``deepcov curve DIR/<config>/<device>``.

Timings on a machine shared with other jobs vary by 2x or more: compare configurations only within one
run of this script, and read the load averages printed beside each section.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = {"first (30 min)": "configs/dqn_random.yaml", "fast": "configs/experiments/dqn_fast.yaml"}
# trained too: the fast loop with the oracle's demonstrations, pretraining and DAgger (2 threads: --sequential)
TRAINED = {**CONFIGS, "fast + oracle": "configs/dqn_fast_expert.yaml"}


def load() -> str:
    return "load " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def matmul_gflops(device: str, n: int = 2048, repeat: int = 10) -> float:
    a, b = torch.randn(n, n, device=device), torch.randn(n, n, device=device)
    for _ in range(2):
        a @ b
    _sync(device)
    t = time.perf_counter()
    for _ in range(repeat):
        a @ b
    _sync(device)
    return 2 * n**3 * repeat / (time.perf_counter() - t) / 1e9


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


class Learner:
    """One configuration's env, policy, collector, buffer, loss and optimizer, as ``dqn.train`` builds them."""

    def __init__(self, path: str, device: str, fill_frames: int = 8192, collector: str = "in-process"):
        from tensordict.nn import TensorDictSequential
        from torchrl.collectors import Collector, MultiAsyncCollector
        from torchrl.envs import MultiStepTransform
        from torchrl.modules import EGreedyModule
        from torchrl.objectives import SoftUpdate

        from deepcov.learners import load_run_config
        from deepcov.learners.dqn import builders as U
        from deepcov.sim.world import World

        config = load_run_config(ROOT / path)
        s = self.s = config.settings
        self.device = device
        world = World(config.world, device, seed=config.seed)
        self.env = U.make_env(world, s.env.num_envs, s.env.observation)
        net = self.net = U.make_network(
            world, s.env.observation, s.model.network, s.model.hidden, s.model.head, s.model.normalize
        ).to(device)
        actor = U.make_actor(net, self.env)
        egreedy = EGreedyModule(self.env.action_spec_unbatched, 0.1, 0.1, 1, device=device)  # as late in training
        self.policy = TensorDictSequential(actor, egreedy)
        self.loss = U.make_loss(actor, self.env, s.loss.loss_function, s.loss.gamma, s.loss.double_dqn)
        self.target = SoftUpdate(self.loss, tau=s.loss.tau)
        self.optim = torch.optim.Adam(self.loss.parameters(), lr=s.optim.lr)
        self.buffer = U.make_buffer(world, self.env, max(fill_frames, s.buffer.batch_size), s.buffer.batch_size, device)
        self.multistep = MultiStepTransform(s.loss.n_steps, s.loss.gamma) if s.loss.n_steps > 1 else None
        if collector == "process":  # TorchRL's collector in a worker process: it collects while this one learns
            make = functools.partial(_make_env, config.world, config.seed, s.env.num_envs, s.env.observation, device)
            self.collector = MultiAsyncCollector(
                [make],
                self.policy,
                frames_per_batch=s.collector.frames_per_batch,
                total_frames=-1,
                device=device,
                storing_device=device,
                num_threads=1,
                num_sub_threads=1,
            )
        else:
            self.collector = Collector(
                self.env,
                self.policy,
                frames_per_batch=s.collector.frames_per_batch,
                total_frames=-1,
                device=device,
                storing_device=device,
                auto_register_policy_transforms=False,
            )
        self._batches = iter(self.collector)
        self.raw_bytes = 0
        while len(self.buffer) < fill_frames:
            self.collect()

    def collect(self) -> int:
        batch = next(self._batches).exclude("collector", "action_value")
        if self.multistep is not None:
            batch = self.multistep.inv(batch)
        if batch is not None:
            batch = batch.reshape(-1)
            self.raw_bytes = batch.bytes() / batch.numel()
            self.buffer.extend(batch)
        return self.s.collector.frames_per_batch

    def update(self) -> None:
        sample = self.buffer.sample()
        out = self.loss(sample)
        self.optim.zero_grad()
        out["loss"].backward()
        torch.nn.utils.clip_grad_norm_(self.loss.parameters(), self.s.optim.max_grad_norm)
        self.optim.step()
        self.target.step()

    def train_batch(self) -> None:
        """One batch of the training loop: collect, the config's gradient steps, the weights to the collector."""
        self.collect()
        for _ in range(self.s.optim.updates_per_batch):
            self.update()
        self.collector.update_policy_weights_()

    def flops_per_sample(self) -> float:
        """Matmul FLOPs of one gradient step per sample: the online network's forward and backward passes
        on the observations and, without gradients, the target network's pass (and with double DQN the
        online network's) on the next observations, as ``DQNLoss`` runs them."""
        from torch.utils.flop_counter import FlopCounterMode

        sample = self.buffer.sample()
        counter = FlopCounterMode(display=False)
        with counter:
            self.net(sample["observation"]).max(-1).values.sum().backward()
            with torch.no_grad():
                for _ in range(2 if self.s.loss.double_dqn else 1):
                    self.net(sample["next", "observation"])
        self.optim.zero_grad()
        return counter.get_total_flops() / self.s.buffer.batch_size

    def replay_bytes(self) -> float:
        storage = self.buffer.storage
        return storage._storage.bytes() / len(storage)

    def timed(self, step, seconds: float) -> float:
        """Calls of ``step`` per second over about ``seconds`` (after one warm-up call)."""
        step()
        _sync(self.device)
        n, start = 0, time.perf_counter()
        while time.perf_counter() - start < seconds or n < 3:
            step()
            n += 1
        _sync(self.device)
        return n / (time.perf_counter() - start)

    def close(self) -> None:
        self.collector.shutdown()


def _make_env(world_config, seed: int, num_envs: int, observation: str, device: str):
    from deepcov.learners.dqn import builders as U
    from deepcov.sim.world import World

    return U.make_env(World(world_config, device, seed=seed), num_envs, observation)


def collectors(path: str, device: str, seconds: float) -> dict:
    """Training frames/s (collect a batch, then the config's gradient steps) with the collector in this
    process on 1 thread, in this process on 2 intra-op threads, and in a worker process
    (``MultiAsyncCollector``, 1 thread each: it collects the next batch while this process learns)."""
    out = {}
    for mode, collector, threads in [
        ("in-process, 1 thread", "in-process", 1),
        ("in-process, 2 threads", "in-process", 2),
        ("worker process + learner, 1 thread each", "process", 1),
    ]:
        torch.set_num_threads(threads)
        learner = Learner(path, device, fill_frames=2048, collector=collector)
        out[mode] = dict(
            frames_per_s=learner.timed(learner.train_batch, seconds) * learner.s.collector.frames_per_batch, load=load()
        )
        learner.close()
    torch.set_num_threads(1)
    return out


def micro(device: str, rounds: int, seconds: float) -> dict:
    """Collection frames/s and gradient samples/s of each config, interleaved over rounds (medians)."""
    out = {}
    learners = {}
    for name, path in CONFIGS.items():
        learners[name] = Learner(path, device)
        threads = learners[name].s.env.threads
    torch.set_num_threads(threads)
    gflops = matmul_gflops(device)
    samples = {name: {"collect": [], "update": []} for name in CONFIGS}
    for _ in range(rounds):
        for name, learner in learners.items():
            samples[name]["collect"].append(
                learner.timed(learner.collect, seconds) * learner.s.collector.frames_per_batch
            )
            samples[name]["update"].append(learner.timed(learner.update, seconds) * learner.s.buffer.batch_size)
    for name, learner in learners.items():
        s = learner.s
        flops = learner.flops_per_sample()
        update = statistics.median(samples[name]["update"])
        collect = statistics.median(samples[name]["collect"])
        ratio = s.optim.updates_per_batch * s.buffer.batch_size / s.collector.frames_per_batch
        out[name] = dict(
            collect_frames_per_s=collect,
            update_samples_per_s=update,
            learn_frames_per_s=update / ratio,
            flops_per_sample=flops,
            update_gflops=flops * update / 1e9,
            fraction_of_matmul=flops * update / 1e9 / gflops,
            replay_bytes_per_transition=learner.replay_bytes(),
            replay_mb_at_buffer_size=learner.replay_bytes() * s.buffer.buffer_size / 1e6,
            uncompressed_mb_at_buffer_size=learner.raw_bytes * s.buffer.buffer_size / 1e6,
        )
        learner.close()
    return dict(matmul_gflops=gflops, load=load(), configs=out)


def train(paths: list[str], device: str, seconds: float, every: int, out_dir: Path, together: bool) -> dict:
    """``deepcov train CONFIG --time-limit SECONDS`` for each config, all at once (one process each, so they
    share whatever else runs on the machine) or one after the other. Returns per config the run
    directory, the command's wall time and the load averages before and after."""
    runs = {}
    for path in paths:
        run_dir = out_dir / Path(path).stem / device
        cmd = [sys.executable, "-m", "deepcov.cli", "train", path, "--run-dir", str(run_dir), "--device", device]
        cmd += ["--time-limit", str(seconds), f"settings.logger.checkpoint_every_frames={every}"]
        runs[path] = dict(run_dir=run_dir, cmd=cmd)
    groups = [paths] if together else [[p] for p in paths]
    for group in groups:
        before, start = load(), time.perf_counter()
        procs = {
            p: subprocess.Popen(runs[p]["cmd"], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            for p in group
        }
        for p, proc in procs.items():
            _, err = proc.communicate()
            if proc.returncode:
                raise RuntimeError(f"{' '.join(runs[p]['cmd'])} failed: {err.decode()[-2000:]}")
            runs[p].update(command_s=time.perf_counter() - start, load_before=before, load_after=load())
    return runs


def score_run(run: dict) -> dict:
    """A run's frames/s (TensorBoard ``charts/*``) and every checkpoint scored on the held-out cases
    (``deepcov curve``'s scoring, ``deepcov.experiments.curve``: ``deepcov/cases/heldout.json``, never the
    validation seed)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from deepcov.experiments.curve import checkpoint_curve, first_reaching
    from deepcov.experiments.heldout import HeldOut
    from deepcov.runs import shipped

    run_dir = run["run_dir"]
    events = EventAccumulator(str(run_dir)).Reload()
    charts = {}
    for tag in ("charts/SPS", "charts/collect_SPS", "charts/learn_SPS"):
        values = [e.value for e in events.Scalars(tag)] if tag in events.Tags()["scalars"] else []
        charts[tag.split("/")[1]] = statistics.median(values[len(values) // 4 :]) if values else None  # past warm-up
    scored = checkpoint_curve(run_dir, HeldOut.read(shipped.resolve_cases("heldout")), progress=False)
    curve, final = scored["points"], scored["final"]
    return dict(
        command_s=run["command_s"],
        load_before=run["load_before"],
        load_after=run["load_after"],
        frames=final["frames"],
        train_s=final["wall_s"],
        sps=charts,
        to_1_15=first_reaching(curve, 1.15),
        to_1_05=first_reaching(curve, 1.05),
        final=final,
        curve=curve,
    )


def _fmt(value, spec: str = ",.0f") -> str:
    return "-" if value is None else format(value, spec)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default_devices = "cpu,cuda" if torch.cuda.is_available() else "cpu"
    p.add_argument("--devices", default=default_devices, help=f"comma-separated (default here: {default_devices})")
    p.add_argument("--seconds", type=float, default=300, help="training time of each config (default 300)")
    p.add_argument("--checkpoint-every", type=int, default=25_000, help="frames between scored checkpoints")
    p.add_argument(
        "--rounds", type=int, default=3, help="interleaved rounds of the throughput measurements (0: skip them)"
    )
    p.add_argument("--round-seconds", type=float, default=3.0, help="seconds of each throughput measurement")
    p.add_argument(
        "--collector-seconds",
        type=float,
        default=20.0,
        help="seconds of each collector placement (in-process 1 or 2 threads, worker process); 0: skip",
    )
    p.add_argument("--skip-training", action="store_true", help="throughput only (no training runs)")
    p.add_argument("--sequential", action="store_true", help="train the configs one after the other, not at once")
    p.add_argument("--out-dir", help="keep the training runs here (default: a temporary directory)")
    p.add_argument("--json", help="write every number here too")
    args = p.parse_args()
    if "cuda" in args.devices and not torch.cuda.is_available():
        print("--devices cuda: no CUDA device is available", file=sys.stderr)
        sys.exit(2)
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        out_dir = Path(args.out_dir) if args.out_dir else Path(tmp)
        for device in args.devices.split(","):
            res = results[device] = {}
            if args.rounds > 0:
                m = res["micro"] = micro(device, args.rounds, args.round_seconds)
                print(f"\n## {device}: matmul {m['matmul_gflops']:.0f} GFLOP/s (float32, 2048^2); {m['load']}")
                print(
                    "| config | collection frames/s | gradient samples/s | learning frames/s | MFLOP/sample | "
                    "update GFLOP/s (of matmul) | replay B/transition | replay MB at buffer size (uncompressed) |"
                )
                print("|-|-|-|-|-|-|-|-|")
                for name, r in m["configs"].items():
                    print(
                        f"| {name} | {r['collect_frames_per_s']:,.0f} | {r['update_samples_per_s']:,.0f} | "
                        f"{r['learn_frames_per_s']:,.0f} | {r['flops_per_sample'] / 1e6:.2f} | "
                        f"{r['update_gflops']:.1f} ({r['fraction_of_matmul']:.0%}) | "
                        f"{r['replay_bytes_per_transition']:.0f} | {r['replay_mb_at_buffer_size']:.0f} "
                        f"({r['uncompressed_mb_at_buffer_size']:.0f}) |",
                        flush=True,
                    )
            if args.collector_seconds > 0:
                res["collectors"] = collectors(CONFIGS["fast"], device, args.collector_seconds)
                print("\n| fast config, collect + learn | frames/s | load |\n|-|-|-|")
                for mode, r in res["collectors"].items():
                    print(f"| {mode} | {r['frames_per_s']:,.0f} | {r['load']} |", flush=True)
            if args.skip_training:
                continue
            res["training"] = {}
            print(f"\n{args.seconds:.0f} s of training each; held-out: 256 cases, >= 99 % success and <= 1.15x / 1.05x")
            print(
                "| config | frames | overall / collection / learning frames/s | time to 1.15x | time to 1.05x | "
                "final checkpoint: success, steps / optimum | loads before; after |"
            )
            print("|-|-|-|-|-|-|-|")
            runs = train(
                list(TRAINED.values()), device, args.seconds, args.checkpoint_every, out_dir, not args.sequential
            )
            for name, path in TRAINED.items():
                r = res["training"][name] = score_run(runs[path])
                sps, f = r["sps"], r["final"]
                reach = [
                    f"{x['wall_s']:.0f} s ({x['frames']:,} frames)" if x else "not reached"
                    for x in (r["to_1_15"], r["to_1_05"])
                ]
                print(
                    f"| {name} | {r['frames']:,} | {_fmt(sps['SPS'])} / {_fmt(sps['collect_SPS'])} / "
                    f"{_fmt(sps['learn_SPS'])} | {reach[0]} | {reach[1]} | {f['success_rate']:.3f}, "
                    f"{_fmt(f['ratio_to_optimal'], '.3f')} | {r['load_before']}; {r['load_after']} |",
                    flush=True,
                )
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
