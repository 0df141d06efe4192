"""Generate the notebooks from the Python source below (nbformat) and execute them (nbclient).

    .venv/bin/python notebooks/build_notebooks.py              # write and execute all four
    .venv/bin/python notebooks/build_notebooks.py 02 03        # only these
    .venv/bin/python notebooks/build_notebooks.py --no-execute # write the sources only

Executed notebooks are stored with their outputs, so they read well without running. Rerun
this script whenever the shipped checkpoints change. The notebooks read
``checkpoints/tabular_single.pt``, ``checkpoints/tabular_random.pt`` and ``checkpoints/dqn.pt``;
the environment variables ``DEEPCOV_TABULAR_SINGLE``, ``DEEPCOV_TABULAR_RANDOM`` and
``DEEPCOV_DQN`` point them at other checkpoints (the kernel inherits this process's
environment). ``tests/test_notebooks.py`` executes every stored notebook and checks that its
sources match this script.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient

HERE = Path(__file__).resolve().parent
TIMEOUT_S = 600  # per cell


def md(text: str) -> nbformat.NotebookNode:
    return nbformat.v4.new_markdown_cell(text.strip("\n"))


def code(text: str) -> nbformat.NotebookNode:
    return nbformat.v4.new_code_cell(text.strip("\n"))


SETUP = r"""
import os
import warnings
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch
from IPython.display import display

%matplotlib inline
plt.rcParams["figure.dpi"] = 72
warnings.filterwarnings("ignore", category=DeprecationWarning)
ROOT = next(p for p in [Path.cwd(), *Path.cwd().parents] if (p / "pyproject.toml").is_file())
os.chdir(ROOT)  # checkpoints/ and configs/ paths are relative to the repository root
torch.set_num_threads(1)
"""

# ----------------------------------------------------------------------------- 01 world
WORLD = [
    md(r"""
# 01 · The world and the ray tracer

The coverage world of `SPEC.md` (the paper's setup): a 20 m × 20 m workspace of 10 × 10 cells, an
object shaped like a bell curve $f(x) = a\,e^{-(x-b)^2/2c^2}$ standing on the ground, 11 boundary points
to cover, a camera with a 40° field of view and 10 m range at five rotations, and 5 rays per view whose
last hit decides what is visible. This notebook draws objects across the paper's ranges, the sensor
model, occlusion, and the oracle's optimal plan.
"""),
    code(
        SETUP
        + r"""
from matplotlib import patheffects

from deepcov import compare, oracle, plots, render
from deepcov.config import WorldConfig
from deepcov.world import World

world = World(WorldConfig(dtype="float64"), seed=0)
c = world.config
print(f"workspace {c.workspace:g} m, {c.grid}x{c.grid} cells of {c.cell_size:g} m, {c.n_points} points, "
      f"cameras {c.cameras_deg} deg, FOV {c.fov_deg:g} deg, range {c.range_m:g} m, {c.n_rays} rays, "
      f"{c.n_actions} actions (9 moves x {c.n_cameras} cameras)")
"""
    ),
    md(r"""
## Objects across the paper's ranges

Random objects draw $a \sim U[1, 18]$, $b \sim U[5, 15]$, $c \sim U[1, 4]$. The 11 points are spread
uniformly in arc length over $[b - 3c, b + 3c]$ (clipped to the workspace); the segments join consecutive
points and close with the base chord. Cells whose centre lies in the convex hull of the points (red)
collide. A red × marks a point no free cell and camera can cover.
"""),
    code(r"""
shapes = [(8, 8, 2), (18, 10, 1), (1, 10, 4), (12, 5, 1.5), (12, 15, 3), (17, 12, 4)]
shape_t = torch.tensor(shapes, dtype=torch.float64)
obj = world.objects(shape_t)
cover = oracle.coverable(world, shape_t)
fig, axes = plt.subplots(2, 3, figsize=(13, 8.6), layout="constrained")
for ax, shape, pts, free, ok in zip(axes.flat, shapes, obj["points"], obj["free"], cover):
    plots.draw_cells(ax, world, free)
    plots.draw_object(ax, world, shape, pts)
    plots.draw_points(ax, pts, crossed=~ok)
    ax.set_title(f"(a, b, c) = {shape}: {int(free.sum())} free cells, {int(ok.sum())}/11 coverable", fontsize=9)
"""),
    code(r"""
# 500 random objects from the paper's ranges: how much room they leave, and whether every point is coverable
draw = World(WorldConfig(), seed=1).reset(batch_size=500)
ok = oracle.coverable(world, draw.shape.double()).all(-1)
print(f"free cells: mean {draw.free.sum(-1).float().mean():.1f}, min {int(draw.free.sum(-1).min())}, "
      f"max {int(draw.free.sum(-1).max())}; objects with an uncoverable point: {int((~ok).sum())} of 500")
"""),
    md(r"""
## The sensor model (the paper's Fig. 1 and 4)

Left: the FOV triangle $F_t = Q(\theta) F_o + x_t$ at the five camera rotations $\theta \in \{-85, -42.5, 0,
42.5, 85\}$° with its five rays, each running from the FOV base to the sensor. Right: a view where the
object blocks rays: a ray sees only the segment it hits last (closest to the sensor), so points inside the
FOV behind the near flank are occluded (×); covered points are ringed.
"""),
    code(r"""
display(plots.sensor_figure(world, (8, 8, 2)))
"""),
    md(r"""
## What each cell sees

The visibility table holds, for every cell centre and camera, the points covered from there
(`World.visibility_table`, `[C, K, P]`). Left: the most points one view from each free cell covers.
Right: from how many (free cell, camera) views each point can be covered — the points low on the flanks
are the hard ones. Below, the best single view: the rays stop at the last segment they hit, so the far
flank stays hidden however wide the FOV.
"""),
    code(r"""
shape = (8.0, 8.0, 2.0)
obj = world.objects(torch.tensor([shape], dtype=torch.float64))
points, free = obj["points"][0], obj["free"][0]
table = world.visibility_table(obj["points"])[0]  # [C, K, P] bool
fig, (left, right) = plt.subplots(1, 2, figsize=(12, 5), layout="constrained")
image = render.draw_cell_values(left, world, table.sum(-1).amax(-1).double(), free, cmap="magma",
                                label="most points covered by one view from each cell")
plots.draw_object(left, world, shape, points, hull=False)
fig.colorbar(image, ax=left, shrink=0.8)
views = (table & free[:, None, None]).sum((0, 1))
right.bar(range(11), views.numpy(), color="tab:blue")
right.set_xticks(range(11), [f"p{k}" for k in range(11)])
right.set_ylabel("(free cell, camera) views covering the point")
right.set_title("how often each point of (8, 8, 2) can be seen", fontsize=9)
score = torch.where(free[:, None], table.sum(-1), -1)  # [C, K] points covered by each free view
best_cell, best_camera = divmod(int(score.argmax()), world.config.n_cameras)
print(f"best single view: cell {best_cell}, camera {world.config.cameras_deg[best_camera]:g}° covers "
      + ", ".join(f"p{k}" for k in range(11) if table[best_cell, best_camera, k]))
"""),
    code(r"""
display(plots.scene_figure(world, shape, cell=best_cell, camera=best_camera, labels=False))
"""),
    md(r"""
## The oracle: fewest steps to cover every point

`deepcov.oracle` solves the grid episode exactly by dynamic programming over (cell, coverage mask),
$2^{11}$ masks per cell. For (8, 8, 2) SPEC §9 expects 88 free start cells, a mean of 5.42 steps,
minimum 4 and maximum 8.
"""),
    code(r"""
steps = oracle.optimal_steps(world, torch.tensor([shape], dtype=torch.float64))[0]  # [C], -1 colliding
ok = steps[free].double()
print(f"{int(free.sum())} free start cells: optimum mean {ok.mean():.2f}, min {int(ok.min())}, max {int(ok.max())}")
fig, ax = plt.subplots(figsize=(6, 5), layout="constrained")
image = render.draw_cell_values(ax, world, steps.double(), free, cmap="viridis_r",
                                label="oracle's fewest steps from each start cell, (8, 8, 2)")
plots.draw_object(ax, world, shape, points, hull=False)
for cell in free.nonzero().squeeze(1).tolist():
    x, y = world.cell_centres[cell].tolist()
    ax.text(x, y, str(int(steps[cell])), ha="center", va="center", fontsize=7,
            path_effects=[patheffects.withStroke(linewidth=2, foreground="white")])
fig.colorbar(image, ax=ax, shrink=0.8);
"""),
    md(r"""
One optimal plan, drawn as in the paper's Fig. 6: agent states numbered and coloured by time, each point
coloured by the step that first covered it, the FOV and rays of every step that covered something.
"""),
    code(r"""
start = 95
plan = oracle.optimal_plan(world, shape, start)
print(f"{len(plan)} steps:", "; ".join(render.action_name(world, a) for a in plan))
display(render.render_episode(world, shape, start, "oracle's optimal plan"))
"""),
    md(r"""
## The optimum over random objects

Held-out cases (random objects with every point coverable, random free start cells), as `deepcov compare
--shapes N --seed S` draws them. Random objects need more steps than (8, 8, 2) on average.
"""),
    code(r"""
shapes, cells = compare.draw_cases(WorldConfig(), 48, seed=7)
best = oracle.case_optimal_steps(world, shapes, cells)
print(f"48 random cases: optimum mean {best.double().mean():.2f}, min {int(best.min())}, max {int(best.max())}")
fig, ax = plt.subplots(figsize=(6, 3), layout="constrained")
ax.hist(best.numpy(), bins=range(int(best.min()), int(best.max()) + 2), color="tab:blue", rwidth=0.9)
ax.set_xlabel("fewest steps")
ax.set_ylabel("cases");
"""),
]

# ----------------------------------------------------------------------------- 02 tabular
TABULAR = [
    md(r"""
# 02 · The paper's tabular Q-values

The paper's learner (SPEC §8) is Q-learning over the state $s = (\text{cell}, n_\text{new}, \hat d)$: the
cell, the number of points the last step covered for the first time, and the distance to the centroid in
0.5 m bins. This notebook loads the shipped checkpoints — `tabular_single.pt` (5000 episodes on (8, 8, 2))
and `tabular_random.pt` (random objects) — draws the learned values over the grid, shows why this state
cannot tell two coverage situations apart, and compares the policy with the oracle's optimum.
"""),
    code(
        SETUP
        + r"""
from deepcov import compare, oracle, plots, render
from deepcov.evaluation import all_start_cases, evaluation_world, run_episodes
from deepcov.learners import checkpoint_config, policy_for_checkpoint
from deepcov.learners.tabular import dense_table
from deepcov.runs import load_checkpoint

SINGLE = Path(os.environ.get("DEEPCOV_TABULAR_SINGLE", "checkpoints/tabular_single.pt"))
RANDOM = Path(os.environ.get("DEEPCOV_TABULAR_RANDOM", "checkpoints/tabular_random.pt"))
data = load_checkpoint(SINGLE)
config = checkpoint_config(data)
q = dense_table(data["table"])  # [states, actions]
world = evaluation_world(config.world)
shape = tuple(config.world.shapes[0])
obj = world.objects(torch.tensor([shape]))
points, free = obj["points"][0], obj["free"][0]
assert data["state"] == "paper", "this notebook reads the paper's state (cell, n_new, d̂)"
print(f"{SINGLE}: {data['episode']} episodes, {data['env_steps']} env steps, state {data['state']!r}, "
      f"table {tuple(q.shape)} with {int((q != 0).any(-1).sum())} visited states; object {shape}")
"""
    ),
    md(r"""
## Max-Q and the greedy action over the grid

For one object $\hat d$ is a function of the cell, so the table is really $Q(\text{cell}, n_\text{new},
a)$. Each panel shows, for one newly-covered count $n_\text{new}$, $\max_a Q$ in every free cell (blank:
colliding or never visited) and the greedy action: an arrow along the move (a dot for "stay"), coloured by
the camera.
"""),
    code(r"""
empty = torch.zeros(11, dtype=torch.bool)

def q_cells(n_new):
    # Q(cell, n_new, ·) of every cell: [C, A]
    return q[world.tabular_index(render.grid_states(world, shape, empty, n_new=n_new))]

Q = torch.stack([q_cells(k) for k in range(12)])  # [n_new, C, A]
visited = (Q != 0).any(-1)  # [n_new, C]
print("cells with a visited state, by n_new:", {k: int(visited[k].sum()) for k in range(12) if visited[k].any()})
shown = [k for k in range(12) if visited[k].sum() >= 5][:4]
fig, axes = plt.subplots(1, len(shown), figsize=(4.6 * len(shown), 4.4), layout="constrained", squeeze=False)
lo, hi = float(Q[shown].max(-1).values[visited[shown]].min()), float(Q[shown].max(-1).values[visited[shown]].max())
for ax, k in zip(axes[0], shown):
    image = render.draw_cell_values(ax, world, Q[k].max(-1).values, free & visited[k], vmin=lo, vmax=hi,
                                    label=f"n_new = {k}: max Q and greedy action")
    render.draw_cell_actions(ax, world, Q[k].argmax(-1), free & visited[k])
    plots.draw_object(ax, world, shape, points, hull=False)
render.camera_legend(axes[0, -1], world)
fig.colorbar(image, ax=axes[0].tolist(), shrink=0.8, label="max_a Q");
"""),
    md(r"""
Per camera: for $n_\text{new} = 0$ (the most visited count), $\max_\text{move} Q(s, \text{move}, \theta)$ for
each camera angle $\theta$ — which rotation the table prefers where.
"""),
    code(r"""
k = world.config.n_cameras
per_camera = Q[0].reshape(-1, 9, k).amax(1)  # [C, K]
fig, axes = plt.subplots(1, k, figsize=(4 * k, 3.8), layout="constrained")
lo, hi = float(per_camera[free & visited[0]].min()), float(per_camera[free & visited[0]].max())
for cam, ax in enumerate(axes):
    image = render.draw_cell_values(ax, world, per_camera[:, cam], free & visited[0], vmin=lo, vmax=hi,
                                    label=f"camera θ = {world.config.cameras_deg[cam]:g}°")
    plots.draw_object(ax, world, shape, points, hull=False)
fig.colorbar(image, ax=axes.tolist(), shrink=0.8, label="max over moves of Q (n_new = 0)");
"""),
    md(r"""
## Why the paper's state aliases coverage situations

The state has no record of *which* points are covered. Every arrival in a cell that covers nothing new
($n_\text{new} = 0$) reads the same entry of the table — at the start with nothing covered, half-way, or
with one point left — while the true values of those situations are far apart. The oracle's exact action
values $Q^*(\text{cell}, \text{mask}, a)$ (`oracle.optimal_q_values`, in reward units) show both sides of
it: the *values* one entry has to stand for, and the *actions* it has to choose between.
"""),
    code(r"""
gamma = config.settings.gamma
qstar_g = oracle.optimal_q_values(world, shape, gamma=gamma)  # [C, 2**P, A], the table's discount
vstar_g = qstar_g.amax(-1)  # [C, M]
cell = 45
masks = torch.arange(1, 2 ** 11 - 1)  # every partial coverage
fig, ax = plt.subplots(figsize=(7, 3.4), layout="constrained")
ax.hist(vstar_g[cell, masks].numpy(), bins=40, color="tab:blue", alpha=0.8)
ax.axvline(float(vstar_g[cell, 0]), color="black", ls="--", label="V* with nothing covered")
ax.axvline(float(Q[0, cell].max()), color="tab:red", lw=2, label="the table's max Q(cell, n_new = 0)")
ax.set_xlabel(f"true value V*(cell {cell}, mask), γ = {gamma:g}")
ax.set_ylabel("coverage masks")
ax.set_title(f"one table entry (cell {cell}, n_new = 0, d̂) stands for all of these situations", fontsize=9)
ax.legend(fontsize=8);
"""),
    md(r"""
The actions: with p0–p5 covered the agent should work on the right flank, with p5–p10 covered on the left.
In some cells no single action is optimal for both, so whichever the table picks, one of the two situations
pays a step there — and since a deterministic policy of this state repeats itself whenever it is back in a
cell with $n_\text{new} = 0$, such losses add up along an episode (or turn into loops that end at the
100-step limit).
"""),
    code(r"""
qstar = oracle.optimal_q_values(world, shape, gamma=1.0)  # undiscounted: Q* = -(steps) + 2 (points left)
left = sum(1 << i for i in range(0, 6))
right = sum(1 << i for i in range(5, 11))
v_left, v_right = qstar[:, left].amax(-1), qstar[:, right].amax(-1)
best_left = qstar[:, left] >= v_left[:, None] - 1e-9
best_right = qstar[:, right] >= v_right[:, None] - 1e-9
disjoint = free & ~(best_left & best_right).any(-1)
print(f"free cells where no single action is optimal for both masks: {int(disjoint.sum())} of {int(free.sum())}")
greedy = Q[0].argmax(-1)  # the table's action in (cell, n_new = 0): the same for both masks
lost = (v_left - qstar[:, left].gather(1, greedy[:, None]).squeeze(1)) + \
       (v_right - qstar[:, right].gather(1, greedy[:, None]).squeeze(1))
lost = torch.where(disjoint, lost, -1.0)
cell = int(lost.argmax())  # the disjoint cell where the table's own choice loses the most
print(f"example: cell {cell}; the table's action there, {render.action_name(world, int(greedy[cell]))}, loses "
      f"{float(lost[cell]):.0f} step(s) summed over the two situations")
"""),
    code(r"""
def mask_scene(ax, mask_bits, title):
    covered = torch.tensor([(mask_bits >> i) & 1 == 1 for i in range(11)])
    plots.draw_cells(ax, world, free)
    plots.draw_object(ax, world, shape, points, hull=False)
    a_best = int(qstar[cell, mask_bits].argmax())
    move, cam = divmod(a_best, world.config.n_cameras)
    dest = world.step(render.grid_states(world, shape, covered).index(torch.tensor([cell])),
                      torch.tensor([a_best])).state.position[0]
    plots.draw_view(ax, world, points, dest, cam, colour="tab:green")
    plots.draw_points(ax, points, colours=["0.55" if v else "white" for v in covered.tolist()])
    ax.scatter(*world.cell_centres[cell].tolist(), marker="*", s=300, color="black", zorder=9)
    a_tab = int(greedy[cell])
    value = qstar[cell, mask_bits]
    ax.set_title(f"{title}\noptimal: {render.action_name(world, a_best)} (Q* = {float(value[a_best]):.0f}); "
                 f"table: {render.action_name(world, a_tab)} (Q* = {float(value[a_tab]):.0f})", fontsize=9)

fig, axes = plt.subplots(1, 2, figsize=(12, 5.6), layout="constrained")
mask_scene(axes[0], left, "p0–p5 covered (grey)")
mask_scene(axes[1], right, "p5–p10 covered (grey)")
fig.suptitle(f"same paper state (cell {cell}, n_new = 0, d̂), two situations: the agent (★) needs different "
             "actions; green: the optimal action's view", fontsize=10);
"""),
    md(r"""
## The learned policy against the optimum

The greedy policy of `tabular_single.pt` from every free start cell of (8, 8, 2), against the oracle's
fewest steps from the same cell (SPEC §9: the paper reports about 12 steps; the optimum averages 5.42).
"""),
    code(r"""
policy = policy_for_checkpoint(data, world)
shapes, cells = all_start_cases(world, shape)
results = run_episodes(world, policy, shapes, cells)
best = oracle.case_optimal_steps(world, shapes, cells)
row = compare.row("tabular", results, best)
steps = torch.tensor([r["steps"] for r in results])
success = torch.tensor([r["success"] for r in results])
print(f"success {row['success_rate']:.3f}; mean steps (successful) {row['mean_steps']:.2f} vs optimum "
      f"{best.double().mean():.2f}; ratio to optimum {row['ratio_to_optimal']:.2f}; "
      f"collisions per episode {row['collisions']:.2f}")
fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.6), layout="constrained")
jitter = (torch.rand(len(cells)) - 0.5) * 0.3
ax.scatter(best + jitter, steps, c=np.where(success, "tab:blue", "tab:red"), s=14)
ax.plot([3, 9], [3, 9], "k--", lw=0.8, label="optimum")
ax.set_xlabel("oracle's fewest steps")
ax.set_ylabel("tabular greedy steps (red: failed)")
ax.legend()
per_cell = torch.full((world.config.n_cells,), float("nan"))
per_cell[cells] = (steps / best).float()
image = render.draw_cell_values(bx, world, per_cell, free, cmap="magma_r",
                                label="tabular steps / optimum from each start cell")
plots.draw_object(bx, world, shape, points, hull=False)
fig.colorbar(image, ax=bx, shrink=0.8);
"""),
    code(r"""
start = int(cells[(steps / best).argmax()]) if bool(success.any()) else int(cells[0])
display(render.render_episode(world, shape, start, "tabular_single (greedy)", policy))
"""),
    md(r"""
## Random objects

`tabular_random.pt` learned with the same state on a new random object every episode (SPEC §9: it barely
learns). On held-out random cases, next to the greedy heuristic, the random policy and the oracle:
"""),
    code(r"""
learned, _ = compare.load_learned({"tabular": str(RANDOM)}, {"tabular"})
shapes, cells = compare.draw_cases(learned["tabular"][1], 48, seed=2024)
result = compare.compare(shapes, cells, learned, progress=False)
print(compare.format_table(result.rows))
"""),
]

# ----------------------------------------------------------------------------- 03 DQN
DQN = [
    md(r"""
# 03 · The DQN's Q-values

`checkpoints/dqn.pt` is a double DQN trained on a new random object every episode (issue 4). Its input is
the observation of `deepcov.observations` (pose, last camera, coverage mask, $(a, b, c)$ and, for the
shipped "after" kind, a one-step look-ahead of all 45 actions with the afterstate of each: the points still
to cover and where they lie from where the action ends), its output 45 action values in *scaled* reward units
(rewards are multiplied by `reward_scale` before learning). Below, values are divided by `reward_scale`, so they are in
the world's reward units: $-1$ per step, $-100$ per collision, $+2$ per newly covered point, discounted by
the run's $\gamma$.
"""),
    code(
        SETUP
        + r"""
from deepcov import compare, oracle, plots, render
from deepcov.evaluation import all_start_cases, evaluation_world, run_episodes
from deepcov.learners import checkpoint_config, policy_for_checkpoint
from deepcov.runs import load_checkpoint
from deepcov.world import State

DQN = Path(os.environ.get("DEEPCOV_DQN", "checkpoints/dqn.pt"))
data = load_checkpoint(DQN)
config = checkpoint_config(data)
s = config.settings
world = evaluation_world(config.world)
policy = policy_for_checkpoint(data, world)
print(f"{DQN}: {data['frames']} frames, observation {s.env.observation!r}, hidden {s.model.hidden}, "
      f"gamma {s.loss.gamma}, reward_scale {s.loss.reward_scale}")

@torch.no_grad()
def q_values(state):
    # the network's action values [B, A], in reward units
    return policy.net(policy.build(world, state)).double() / s.loss.reward_scale

def bits(covered):
    return (covered.long() << torch.arange(covered.shape[-1])).sum(-1)

def free_of(shape):
    return world.objects(torch.tensor([shape], dtype=world.dtype))["free"][0]
"""
    ),
    md(r"""
## Q-value maps for one shape and coverage mask, per camera angle

The agent is put in every cell of (8, 8, 2) with nothing covered (as after reset). Each panel: for one
camera angle $\theta$, $\max_\text{move} Q(s, \text{move}, \theta)$; the last panel: $\max_a Q$ and the
greedy action (arrow along the move, coloured by the camera).
"""),
    code(r"""
def camera_maps(shape, covered, camera=-1, t=0, title=""):
    state = render.grid_states(world, shape, covered, camera=camera, t=t)
    q = q_values(state)  # [C, A]
    free = free_of(shape)
    points = state.points[0]
    k = world.config.n_cameras
    per_camera = q.reshape(-1, 9, k).amax(1)
    lo, hi = float(per_camera[free].min()), float(per_camera[free].max())
    fig, axes = plt.subplots(1, k + 1, figsize=(3.6 * (k + 1), 3.6), layout="constrained")
    for cam in range(k):
        image = render.draw_cell_values(axes[cam], world, per_camera[:, cam], free, vmin=lo, vmax=hi,
                                        label=f"θ = {world.config.cameras_deg[cam]:g}°")
    render.draw_cell_values(axes[k], world, q.amax(-1), free, vmin=lo, vmax=hi, label="max Q, greedy action")
    render.draw_cell_actions(axes[k], world, q.argmax(-1), free)
    for ax in axes:
        plots.draw_object(ax, world, shape, points, hull=False)
        plots.draw_points(ax, points, colours=["0.25" if v else "white" for v in covered.tolist()],
                          numbers=False, size=18)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.colorbar(image, ax=axes.tolist(), shrink=0.8, label="Q (reward units)")
    fig.suptitle(f"{title} (covered points dark; arrow colours: camera -85° red, -42.5° orange, 0° green, "
                 "42.5° blue, 85° purple)", fontsize=10)
    return fig

shape = (8.0, 8.0, 2.0)
empty = torch.zeros(11, dtype=torch.bool)
camera_maps(shape, empty, title="(8, 8, 2), nothing covered");
"""),
    md(r"""
With the left flank already covered (grey points) the values over the left half drop — nothing is left to
gain there — and the greedy arrows turn towards the uncovered right flank.
"""),
    code(r"""
left_done = torch.tensor([i <= 5 for i in range(11)])
camera_maps(shape, left_done, camera=2, t=4, title="(8, 8, 2), p0–p5 covered, last camera 0°, t = 4");
"""),
    md(r"""
## How the maps move as a, b, c change

$\max_a Q$ with nothing covered, changing one parameter at a time from (8, 8, 2): the height $a$, the
centre $b$, the width $c$. The high-value region follows the object.
"""),
    code(r"""
rows = {"a": [(3, 8, 2), (8, 8, 2), (16, 8, 2)], "b": [(8, 6, 2), (8, 10, 2), (8, 14, 2)],
        "c": [(8, 10, 1), (8, 10, 2.5), (8, 10, 4)]}
fig, axes = plt.subplots(3, 3, figsize=(11, 11), layout="constrained")
for row, (name, shapes) in zip(axes, rows.items()):
    for ax, sh in zip(row, shapes):
        state = render.grid_states(world, sh, empty)
        v = q_values(state).amax(-1)
        free = free_of(sh)
        image = render.draw_cell_values(ax, world, v, free, label=f"vary {name}: (a, b, c) = {sh}")
        plots.draw_object(ax, world, sh, state.points[0], hull=False)
        ax.set_xticks([])
        ax.set_yticks([])
        fig.colorbar(image, ax=ax, shrink=0.7)
"""),
    md(r"""
## The DQN's values against the oracle's true values

For a fixed object the oracle computes the true optimal action values $Q^*(\text{cell}, \text{mask}, a)$ by
value iteration (`oracle.optimal_q_values`, with the DQN's $\gamma$, in reward units). With $\gamma = 1$,
$Q^*(s, a) = -w_1 (1 + D(s')) - w_2 [\text{collided}] + w_3 |\text{points left}|$: minus the fewest
steps to go, plus 2 for every point still to cover. We compare on the states the DQN's own greedy episodes
visit from every free start of (8, 8, 2) (the network also sees the step count and the last camera; both
are taken from the episode).
"""),
    code(r"""
def visited_states(shape):
    # every state of the greedy episodes from all free starts: one State [N]
    shapes, cells = all_start_cases(world, shape)
    state = world.reset(shapes=shapes.to(world.dtype), start_cell=cells)
    seen = []
    for _ in range(world.config.max_steps):  # one step of all unfinished episodes per iteration
        seen.append(state)
        out = world.step(state, policy(world, state))
        alive = (~out.done).nonzero().squeeze(1)
        if alive.numel() == 0:
            break
        state = out.state.index(alive)
    return State(**{f: torch.cat([getattr(x, f) for x in seen]) for f in State.__dataclass_fields__})

def distinct(states):
    # the first visit of every distinct (cell, coverage mask): a State [N']
    key = states.cell * 2 ** states.covered.shape[-1] + bits(states.covered)
    order = torch.argsort(key, stable=True)
    first = torch.ones_like(order, dtype=torch.bool)
    first[1:] = key[order][1:] != key[order][:-1]
    return states.index(order[first].sort().values)

states = distinct(visited_states(shape))
qnet = q_values(states)  # [N, A]
qstar = oracle.optimal_q_values(world, shape, gamma=s.loss.gamma)[states.cell, bits(states.covered)]  # [N, A]
finite = torch.isfinite(qstar).all(-1)
qnet, qstar, states = qnet[finite], qstar[finite], states.index(finite.nonzero().squeeze(1))
v_net, v_star = qnet.amax(-1), qstar.amax(-1)
choice = qnet.argmax(-1)
regret = v_star - qstar.gather(1, choice[:, None]).squeeze(1)  # reward lost by the greedy choice
corr = torch.corrcoef(torch.stack([v_net, v_star]))[0, 1]
print(f"{len(v_net)} distinct visited (cell, mask) states: mean V_net - V* = {(v_net - v_star).mean():.2f} "
      f"(mean |V_net - V*| {(v_net - v_star).abs().mean():.2f}, correlation {corr:.3f}); greedy action optimal in "
      f"{(regret < 1e-6).double().mean():.1%} of them, mean regret {regret.mean():.2f}")
fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.8), layout="constrained")
left = (states.targets & ~states.covered).sum(-1)
sc = ax.scatter(v_star, v_net, c=left, s=10, cmap="viridis")
lim = [float(min(v_star.min(), v_net.min())) - 1, float(max(v_star.max(), v_net.max())) + 1]
ax.plot(lim, lim, "k--", lw=0.8)
ax.set_xlabel("oracle V*(s) = max_a Q*(s, a)")
ax.set_ylabel("DQN max_a Q(s, a)")
fig.colorbar(sc, ax=ax, label="points left to cover")
ok = qstar > -50  # actions without a collision
bx.scatter(qstar[ok], qnet[ok], s=2, alpha=0.3)
lim = [float(qstar[ok].min()) - 1, float(qstar[ok].max()) + 1]
bx.plot(lim, lim, "k--", lw=0.8)
bx.set_xlabel("oracle Q*(s, a), every non-colliding action")
bx.set_ylabel("DQN Q(s, a)");
"""),
    md(r"""
A constant offset between the network's values and the true ones does not change what the agent does:
the greedy action depends only on how the actions of one state are ordered. The *regret* — the true value
lost by taking the network's greedy action instead of the best one, $V^*(s) - Q^*(s, a_\text{DQN})$, about
one step per unit — measures that ordering, state by state.

## Where it errs

The visited states whose greedy action loses the most reward against the oracle's best action; the worst
one drawn: covered points grey, the agent ★, the DQN's chosen view in red and the optimal one in green.
"""),
    code(r"""
order = regret.argsort(descending=True)[:5]
for i in order.tolist():
    a, b = int(choice[i]), int(qstar[i].argmax())
    print(f"cell {int(states.cell[i]):3d}, t {int(states.t[i]):2d}, covered {int(states.covered[i].sum()):2d}/11: "
          f"DQN {render.action_name(world, a)} (Q* {float(qstar[i, a]):6.2f}, Q {float(qnet[i, a]):6.2f}), "
          f"best {render.action_name(world, b)} (Q* {float(v_star[i]):6.2f}), regret {float(regret[i]):.2f}")

i = int(order[0])
one = states.index(torch.tensor([i]))
fig, ax = plt.subplots(figsize=(6.4, 6), layout="constrained")
points = one.points[0]
plots.draw_cells(ax, world, free_of(shape))
plots.draw_object(ax, world, shape, points, hull=False)
for action, colour in ((int(choice[i]), "tab:red"), (int(qstar[i].argmax()), "tab:green")):
    dest = world.step(one, torch.tensor([action])).state.position[0]
    plots.draw_view(ax, world, points, dest, action % world.config.n_cameras, colour=colour)
plots.draw_points(ax, points, colours=["0.55" if v else "white" for v in one.covered[0].tolist()])
ax.scatter(*one.position[0].tolist(), marker="*", s=300, color="black", zorder=9)
ax.set_title(f"worst visited state: regret {float(regret[i]):.2f} (red: DQN, green: optimal)", fontsize=9);
"""),
    md(r"""
## Over random shapes

The same comparison of values over several random held-out objects: the mean error of $\max_a Q$ and how
often the greedy action is optimal, on the distinct states of the DQN's own episodes from every free start
(at most about 300 per object).
"""),
    code(r"""
shapes, _ = compare.draw_cases(config.world, 4, seed=11)
for sh in shapes.tolist():
    st = distinct(visited_states(tuple(sh)))
    sub = st.index(torch.arange(0, st.batch_size, max(1, st.batch_size // 300)))
    qn = q_values(sub)
    qs = oracle.optimal_q_values(world, tuple(sh), gamma=s.loss.gamma)[sub.cell, bits(sub.covered)]
    fin = torch.isfinite(qs).all(-1)
    qn, qs = qn[fin], qs[fin]
    rg = qs.amax(-1) - qs.gather(1, qn.argmax(-1, keepdim=True)).squeeze(1)
    print(f"({sh[0]:5.2f}, {sh[1]:5.2f}, {sh[2]:4.2f}): {len(qn):4d} states, mean |V_net - V*| "
          f"{(qn.amax(-1) - qs.amax(-1)).abs().mean():6.2f}, greedy optimal {(rg < 1e-6).double().mean():6.1%}")
"""),
]

# ----------------------------------------------------------------------------- 04 learning curves
CURVES = [
    md(r"""
# 04 · Learning curves

Training runs write TensorBoard event files with one vocabulary for every learner, against environment
steps (`charts/episodic_return`, `charts/episodic_length`, `charts/SPS`, `charts/epsilon`, the DQN's
`losses/*`, `validation/*`; docs/metrics.md). This notebook reads them with
tensorboard's `EventAccumulator` and plots them as in the paper's Fig. 5. It starts two small runs itself
in a temporary directory — a few hundred tabular episodes on (8, 8, 2) and a few thousand DQN frames — so it
runs anywhere in a minute or two; point `RUNS` at real run directories (e.g. `runs/paper_single`) to plot
those instead.
"""),
    code(
        SETUP
        + r"""
import subprocess
import sys
import tempfile

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from deepcov import render
from deepcov.plots_training import moving_mean

tmp = Path(tempfile.mkdtemp(prefix="deepcov_curves_"))
COMMANDS = {
    "tabular (8, 8, 2)": ["configs/paper_single.yaml", "settings.episodes=300", "settings.eval_every=50",
                          "settings.checkpoint_every=10000"],
    "dqn (random objects)": ["configs/dqn_random.yaml", "settings.collector.total_frames=4096",
                             "settings.env.num_envs=16", "settings.collector.frames_per_batch=128",
                             "settings.collector.init_random_frames=1024", "settings.collector.eps_frames=3072",
                             "settings.logger.log_every_frames=256", "settings.logger.val_every_frames=1024",
                             "settings.logger.val_cases=16", "settings.logger.checkpoint_every_frames=100000",
                             "settings.logger.figure_every_frames=100000"],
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
"""
    ),
    md(r"""
## Reading the event files

`EventAccumulator(path).Reload()` parses one event file; `Tags()["scalars"]` lists what was logged and
`Scalars(tag)` returns `(wall_time, step, value)` events. `deepcov.render.read_scalars` does this for every
event file under a run directory.
"""),
    code(r"""
for label, run_dir in RUNS.items():
    for path in sorted(run_dir.rglob("events.out.tfevents*")):
        acc = EventAccumulator(str(path), size_guidance={"scalars": 0})
        acc.Reload()
        print(f"{label}: {path.relative_to(tmp)}")
        for tag in acc.Tags()["scalars"]:
            events = acc.Scalars(tag)
            last = events[-1]
            print(f"    {tag:32s} {len(events):5d} points, last step {last.step}, last value {last.value:.3f}")
"""),
    md(r"""
## Fig. 5 (a, b): the tabular learner on one object

(a) the discounted episodic reward ($\gamma = 0.8$, what the paper plots) and (b) the coverage time per
episode, with a trailing mean, from the run's per-episode log `episodes.npz` (the paper's x-axis is the
episode). The paper's run is 5000 episodes long and plateaus after about 2000; this
small run shows the start of it.
"""),
    code(r"""
tab = np.load(RUNS["tabular (8, 8, 2)"] / "episodes.npz")
fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 3.8), layout="constrained")
for axis, key, name, colour in ((ax, "discounted", "(a) discounted reward", "tab:blue"),
                                (bx, "steps", "(b) coverage time (steps)", "tab:red")):
    y = tab[key]
    x = np.arange(1, len(y) + 1)
    axis.plot(x, y, color=colour, alpha=0.3, lw=0.6)
    axis.plot(x, moving_mean(y, 25), color=colour, lw=1.6, label="mean of 25 episodes")
    axis.set_xlabel("episode")
    axis.set_title(name, fontsize=10)
    axis.grid(alpha=0.3)
    axis.legend()
"""),
    md(r"""
## All curves of both runs

`deepcov render --curves RUN_DIR ... --out FILE.png` draws the same figure from the command line: reward,
coverage time and validation success per run, against environment steps for every learner.
"""),
    code(r"""
display(render.curves_figure(RUNS, window=10))
"""),
    code(r"""
import shutil

shutil.rmtree(tmp)  # the small runs were only for this notebook
"""),
]

NOTEBOOKS = {
    "01_world": WORLD,
    "02_tabular_q_values": TABULAR,
    "03_dqn_q_values": DQN,
    "04_learning_curves": CURVES,
}


def build(name: str) -> nbformat.NotebookNode:
    """The notebook ``name`` (a key of NOTEBOOKS), unexecuted."""
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.from_dict(cell) for cell in NOTEBOOKS[name]]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nb.metadata["language_info"] = {"name": "python"}
    return nb


def execute(nb: nbformat.NotebookNode, timeout: int = TIMEOUT_S) -> nbformat.NotebookNode:
    """Run every cell in a fresh python3 kernel started in notebooks/; raises CellExecutionError on an error."""
    NotebookClient(nb, timeout=timeout, kernel_name="python3", resources={"metadata": {"path": str(HERE)}}).execute()
    return nb


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("only", nargs="*", help="notebook name prefixes to build (default: all)")
    parser.add_argument("--no-execute", action="store_true", help="write the sources without outputs")
    args = parser.parse_args(argv)
    names = [n for n in NOTEBOOKS if not args.only or any(n.startswith(p) for p in args.only)]
    if not names:
        parser.error(f"no notebook matches {args.only}")
    for name in names:
        nb = build(name)
        started = time.perf_counter()
        if not args.no_execute:
            execute(nb)
        path = HERE / f"{name}.ipynb"
        nbformat.write(nb, path)
        print(f"wrote {path.relative_to(HERE.parent)} ({time.perf_counter() - started:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
