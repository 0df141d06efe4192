# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 04 · Learning curves
#
# Training runs write TensorBoard event files with one vocabulary for every learner, against environment
# steps (`charts/episodic_return`, `charts/episodic_length`, `charts/SPS`, `charts/epsilon`, the DQN's
# `losses/*`, `validation/*`; docs/metrics.md). This notebook reads them with
# tensorboard's `EventAccumulator` and plots them as in the paper's Fig. 5. It starts two small runs itself
# in a temporary directory — a few hundred tabular episodes on (8, 8, 2) and a few thousand DQN frames — so it
# runs anywhere in a minute or two; point `RUNS` at real run directories (e.g. `runs/paper_single`) to plot
# those instead.

# %%
import os
import warnings
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch
from IPython.display import display

# %matplotlib inline
plt.rcParams["figure.dpi"] = 100
warnings.filterwarnings("ignore", category=DeprecationWarning)
ROOT = next(p for p in [Path.cwd(), *Path.cwd().parents] if (p / "pyproject.toml").is_file())
os.chdir(ROOT)  # checkpoints/ and configs/ paths are relative to the repository root
torch.set_num_threads(1)

import subprocess
import sys
import tempfile

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from deepcov.figures import render
from deepcov.figures.training import moving_mean, oracle_mean_steps
from deepcov.sim.config import WorldConfig

tmp = Path(tempfile.mkdtemp(prefix="deepcov_curves_"))
COMMANDS = {
    "tabular (8, 8, 2)": [
        "configs/paper_single.yaml",
        "settings.episodes=300",
        "settings.val_every=50",
        "settings.checkpoint_every=10000",
    ],
    "dqn (random objects)": [
        "configs/dqn_random.yaml",
        "settings.collector.total_frames=4096",
        "settings.env.num_envs=16",
        "settings.collector.frames_per_batch=128",
        "settings.collector.init_random_frames=1024",
        "settings.collector.eps_frames=3072",
        "settings.logger.log_every_frames=256",
        "settings.logger.val_every_frames=1024",
        "settings.logger.val_cases=16",
        "settings.logger.checkpoint_every_frames=100000",
        "settings.logger.figure_every_frames=100000",
    ],
}
RUNS = {}
for label, (config, *overrides) in COMMANDS.items():
    run_dir = tmp / label.split()[0]
    argv = [sys.executable, "-m", "deepcov.cli", "train", config, "--run-dir", str(run_dir), *overrides]
    print("deepcov train", config, "--run-dir", run_dir, *overrides)
    done = subprocess.run(argv, capture_output=True, text=True)
    if done.returncode:
        raise RuntimeError(done.stderr.strip().splitlines()[-1])
    print("    wrote", ", ".join(sorted(p.name for p in run_dir.iterdir())))
    RUNS[label] = run_dir

# %% [markdown]
# ## Reading the event files
#
# `EventAccumulator(path).Reload()` parses one event file; `Tags()["scalars"]` lists what was logged and
# `Scalars(tag)` returns `(wall_time, step, value)` events. `deepcov.figures.render.read_scalars` does this for every
# event file under a run directory.

# %%
for label, run_dir in RUNS.items():
    for path in sorted(run_dir.rglob("events.out.tfevents*")):
        acc = EventAccumulator(str(path), size_guidance={"scalars": 0})
        acc.Reload()
        print(f"{label}: {path.relative_to(tmp)}")
        for tag in acc.Tags()["scalars"]:
            events = acc.Scalars(tag)
            last = events[-1]
            print(f"    {tag:32s} {len(events):5d} points, last step {last.step}, last value {last.value:.3f}")

# %% [markdown]
# ## Fig. 5 (a, b): the tabular learner on one object
#
# (a) the discounted episodic reward ($\gamma = 0.8$, what the paper plots) and (b) the coverage time per
# episode, with a trailing mean, from the run's per-episode log `episodes.npz` (the paper's x-axis is the
# episode). The paper's run is 5000 episodes long and plateaus after about 2000; this
# small run shows the start of it.

# %%
tab = np.load(RUNS["tabular (8, 8, 2)"] / "episodes.npz")
best, what = oracle_mean_steps(WorldConfig(shapes=[(8.0, 8.0, 2.0)]))  # the oracle, over the free starts
fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 3.8), layout="constrained")
for axis, key, name, ylabel, colour in (
    (ax, "discounted", "(a) discounted reward, (a, b, c) = (8, 8, 2)", "discounted episodic reward", "tab:blue"),
    (bx, "steps", "(b) coverage time, (a, b, c) = (8, 8, 2)", "coverage time (steps per episode)", "tab:red"),
):
    y = tab[key]
    x = np.arange(1, len(y) + 1)
    axis.plot(x, y, color=colour, alpha=0.3, lw=0.6, label="per episode")
    axis.plot(x, moving_mean(y, 25), color=colour, lw=1.6, label="mean of 25 episodes")
    axis.set_xlabel("training episode")
    axis.set_ylabel(ylabel)
    axis.set_title(name, fontsize=10)
    axis.grid(alpha=0.3)
bx.axhline(best, color="black", ls="--", lw=1.0, label=f"{what}: {best:.2f}")
for axis in (ax, bx):
    axis.legend(fontsize=8)

# %% [markdown]
# ## All curves of both runs
#
# `deepcov render --curves RUN_DIR ... --out FILE.png` draws the same figure from the command line: reward,
# coverage time and validation success per run, against environment steps for every learner.

# %%
display(render.curves_figure(RUNS, window=10))

# %%
import shutil

shutil.rmtree(tmp)  # the small runs were only for this notebook
