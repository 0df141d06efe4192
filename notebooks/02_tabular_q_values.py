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
# # 02 · The paper's tabular Q-values
#
# The paper's learner (world.md §8) is Q-learning over the state $s = (\text{cell}, n_\text{new}, \hat d)$: the
# cell, the number of points the last step covered for the first time, and the distance to the centroid in
# 0.5 m bins. This notebook loads the shipped checkpoints — `tabular_single.pt` (5000 episodes on (8, 8, 2))
# and `tabular_random.pt` (random objects) — draws the learned values over the grid, shows why this state
# cannot tell two coverage situations apart, and compares the policy with the oracle's optimum.
#
# The checkpoints to explore are the parameters below: point them at your own runs
# (`runs/NAME/checkpoint.pt`). Run it with `jupyter lab notebooks/`; the controls under
# "Explore" redraw the values for any object, coverage mask, camera and start cell.

# %% tags=["parameters"]
SINGLE = "checkpoints/tabular_single.pt"  # a tabular checkpoint with the paper's state, trained on one object
RANDOM = "checkpoints/tabular_random.pt"  # a tabular checkpoint trained on random objects

# %%
import os
import warnings
from pathlib import Path

import matplotlib.pyplot as plt
import torch
from IPython.display import display

# %matplotlib inline
plt.rcParams["figure.dpi"] = 100
warnings.filterwarnings("ignore", category=DeprecationWarning)
ROOT = next(p for p in [Path.cwd(), *Path.cwd().parents] if (p / "pyproject.toml").is_file())
os.chdir(ROOT)  # checkpoints/ and configs/ paths are relative to the repository root
torch.set_num_threads(1)

from deepcov.eval.scoring import evaluation_world, run_episodes
from deepcov.experiments import compare
from deepcov.figures import render
from deepcov.figures.explore import explorer, explorer_figure
from deepcov.learners import checkpoint_config, policy_for_checkpoint
from deepcov.learners.tabular.policy import dense_table
from deepcov.runs import shipped
from deepcov.runs.checkpoints import load_checkpoint
from deepcov.sim import draw, oracle
from deepcov.sim.cases import all_start_cases, draw_cases
from deepcov.sim.observations import paper_index

data = load_checkpoint(shipped.resolve_checkpoint(SINGLE))  # a file, or the shipped one it names
config = checkpoint_config(data)
q = dense_table(data["table"])  # [states, actions]
world = evaluation_world(config.world)
shape = tuple(config.world.shapes[0])
obj = world.objects(torch.tensor([shape]))
points, free = obj["points"][0], obj["free"][0]
assert data["state"] == "paper", "this notebook reads the paper's state (cell, n_new, d̂)"
print(
    f"{SINGLE}: {data['episode']} episodes, {data['env_steps']} env steps, state {data['state']!r}, "
    f"table {tuple(q.shape)} with {int((q != 0).any(-1).sum())} visited states; object {shape}"
)

# %% [markdown]
# ## Max-Q and the greedy action over the grid
#
# For one object $\hat d$ is a function of the cell, so the table is really $Q(\text{cell}, n_\text{new},
# a)$. Each panel shows, for one newly-covered count $n_\text{new}$, $\max_a Q$ in every free cell (blank:
# colliding or never visited) and the greedy action: an arrow along the move (a dot for "stay"), coloured by
# the camera.

# %%
empty = torch.zeros(11, dtype=torch.bool)


def q_cells(n_new):
    # Q(cell, n_new, ·) of every cell: [C, A]
    return q[paper_index(world, render.grid_states(world, shape, empty, n_new=n_new))]


Q = torch.stack([q_cells(k) for k in range(12)])  # [n_new, C, A]
visited = (Q != 0).any(-1)  # [n_new, C]
print("cells with a visited state, by n_new:", {k: int(visited[k].sum()) for k in range(12) if visited[k].any()})
shown = [k for k in range(12) if visited[k].sum() >= 5][:4]
fig, axes = plt.subplots(1, len(shown), figsize=(4.6 * len(shown), 4.4), layout="constrained", squeeze=False)
lo, hi = float(Q[shown].max(-1).values[visited[shown]].min()), float(Q[shown].max(-1).values[visited[shown]].max())
for ax, k in zip(axes[0], shown):
    image = render.draw_cell_values(
        ax,
        world,
        Q[k].max(-1).values,
        free & visited[k],
        vmin=lo,
        vmax=hi,
        label=f"n_new = {k}: max Q and greedy action",
    )
    render.draw_cell_actions(ax, world, Q[k].argmax(-1), free & visited[k])
    draw.draw_object(ax, world, shape, points, hull=False)
render.camera_legend(axes[0, -1], world)
fig.colorbar(image, ax=axes[0].tolist(), shrink=0.8, label="max_a Q")
# %% [markdown]
# Per camera: for $n_\text{new} = 0$ (the most visited count), $\max_\text{move} Q(s, \text{move}, \theta)$ for
# each camera angle $\theta$ — which rotation the table prefers where.

# %%
k = world.config.n_cameras
per_camera = Q[0].reshape(-1, 9, k).amax(1)  # [C, K]
fig, axes = plt.subplots(1, k, figsize=(4 * k, 3.8), layout="constrained")
lo, hi = float(per_camera[free & visited[0]].min()), float(per_camera[free & visited[0]].max())
for cam, ax in enumerate(axes):
    image = render.draw_cell_values(
        ax,
        world,
        per_camera[:, cam],
        free & visited[0],
        vmin=lo,
        vmax=hi,
        label=f"camera θ = {world.config.cameras_deg[cam]:g}°",
    )
    draw.draw_object(ax, world, shape, points, hull=False)
fig.colorbar(image, ax=axes.tolist(), shrink=0.8, label="max over moves of Q (n_new = 0)")
# %% [markdown]
# ## Why the paper's state aliases coverage situations
#
# The state has no record of *which* points are covered. Every arrival in a cell that covers nothing new
# ($n_\text{new} = 0$) reads the same entry of the table — at the start with nothing covered, half-way, or
# with one point left — while the true values of those situations are far apart. The oracle's exact action
# values $Q^*(\text{cell}, \text{mask}, a)$ (`oracle.optimal_q_values`, in reward units) show both sides of
# it: the *values* one entry has to stand for, and the *actions* it has to choose between.

# %%
gamma = config.settings.gamma
qstar_g = oracle.optimal_q_values(world, shape, gamma=gamma)  # [C, 2**P, A], the table's discount
vstar_g = qstar_g.amax(-1)  # [C, M]
cell = 45
masks = torch.arange(1, 2**11 - 1)  # every partial coverage
fig, ax = plt.subplots(figsize=(7, 3.4), layout="constrained")
ax.hist(vstar_g[cell, masks].numpy(), bins=40, color="tab:blue", alpha=0.8)
ax.axvline(float(vstar_g[cell, 0]), color="black", ls="--", label="V* with nothing covered")
ax.axvline(float(Q[0, cell].max()), color="tab:red", lw=2, label="the table's max Q(cell, n_new = 0)")
ax.set_xlabel(f"true value V*(cell {cell}, mask), γ = {gamma:g}")
ax.set_ylabel("coverage masks")
ax.set_title(f"one table entry (cell {cell}, n_new = 0, d̂) stands for all of these situations", fontsize=9)
ax.legend(fontsize=8)
# %% [markdown]
# The actions: with p0–p5 covered the agent should work on the right flank, with p5–p10 covered on the left.
# In some cells no single action is optimal for both, so whichever the table picks, one of the two situations
# pays a step there — and since a deterministic policy of this state repeats itself whenever it is back in a
# cell with $n_\text{new} = 0$, such losses add up along an episode (or turn into loops that end at the
# 100-step limit).

# %%
qstar = oracle.optimal_q_values(world, shape, gamma=1.0)  # undiscounted: Q* = -(steps) + 2 (points left)
left = sum(1 << i for i in range(0, 6))
right = sum(1 << i for i in range(5, 11))
v_left, v_right = qstar[:, left].amax(-1), qstar[:, right].amax(-1)
best_left = qstar[:, left] >= v_left[:, None] - 1e-9
best_right = qstar[:, right] >= v_right[:, None] - 1e-9
disjoint = free & ~(best_left & best_right).any(-1)
print(f"free cells where no single action is optimal for both masks: {int(disjoint.sum())} of {int(free.sum())}")
greedy = Q[0].argmax(-1)  # the table's action in (cell, n_new = 0): the same for both masks
lost = (v_left - qstar[:, left].gather(1, greedy[:, None]).squeeze(1)) + (
    v_right - qstar[:, right].gather(1, greedy[:, None]).squeeze(1)
)
lost = torch.where(disjoint, lost, -1.0)
cell = int(lost.argmax())  # the disjoint cell where the table's own choice loses the most
print(
    f"example: cell {cell}; the table's action there, {render.action_name(world, int(greedy[cell]))}, loses "
    f"{float(lost[cell]):.0f} step(s) summed over the two situations"
)


# %%
def mask_scene(ax, mask_bits, title):
    covered = torch.tensor([(mask_bits >> i) & 1 == 1 for i in range(11)])
    draw.draw_cells(ax, world, free)
    draw.draw_object(ax, world, shape, points, hull=False)
    a_best = int(qstar[cell, mask_bits].argmax())
    move, cam = divmod(a_best, world.config.n_cameras)
    dest = world.step(
        render.grid_states(world, shape, covered).index(torch.tensor([cell])), torch.tensor([a_best])
    ).state.position[0]
    draw.draw_view(ax, world, points, dest, cam, colour="tab:green")
    draw.draw_points(ax, points, colours=["0.55" if v else "white" for v in covered.tolist()])
    ax.scatter(*world.cell_centres[cell].tolist(), marker="*", s=300, color="black", zorder=9)
    a_tab = int(greedy[cell])
    value = qstar[cell, mask_bits]
    ax.set_title(
        f"{title}\noptimal: {render.action_name(world, a_best)} (Q* = {float(value[a_best]):.0f}); "
        f"table: {render.action_name(world, a_tab)} (Q* = {float(value[a_tab]):.0f})",
        fontsize=9,
    )


fig, axes = plt.subplots(1, 2, figsize=(12, 5.6), layout="constrained")
mask_scene(axes[0], left, "p0–p5 covered (grey)")
mask_scene(axes[1], right, "p5–p10 covered (grey)")
fig.suptitle(
    f"same paper state (cell {cell}, n_new = 0, d̂), two situations: the agent (★) needs different "
    "actions; green: the optimal action's view",
    fontsize=10,
)
# %% [markdown]
# ## The learned policy against the optimum
#
# The greedy policy of `tabular_single.pt` from every free start cell of (8, 8, 2), against the oracle's
# fewest steps from the same cell (world.md §9: the paper reports about 12 steps; the optimum averages 5.42).

# %%
policy = policy_for_checkpoint(data, world)
cases = all_start_cases(world, shape)
cells = cases.start_cells
results = run_episodes(world, policy, cases)
best = oracle.case_optimal_steps(world, cases.objects, cells)
row = compare.row("tabular", results, best)
steps = torch.tensor([r["steps"] for r in results])
success = torch.tensor([r["success"] for r in results])
print(
    f"success {row['success_rate']:.3f}; mean steps (successful) {row['mean_steps']:.2f} vs optimum "
    f"{best.double().mean():.2f}; ratio to optimum {row['ratio_to_optimal']:.2f}; "
    f"collisions per episode {row['collisions']:.2f}"
)
fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.6), layout="constrained")
jitter = (torch.rand(len(cells)) - 0.5) * 0.3
ax.scatter((best + jitter)[success], steps[success], color="tab:blue", s=14, label="covered everything")
if bool((~success).any()):
    ax.scatter((best + jitter)[~success], steps[~success], color="tab:red", s=14, label="failed (100-step limit)")
ax.plot([3, 9], [3, 9], "k--", lw=0.8, label="optimum")
ax.set_xlabel("oracle's fewest steps")
ax.set_ylabel("tabular greedy steps")
ax.legend()
per_cell = torch.full((world.config.n_cells,), float("nan"))
per_cell[cells] = (steps / best).float()
image = render.draw_cell_values(
    bx, world, per_cell, free, cmap="magma_r", label="tabular steps / optimum from each start cell"
)
draw.draw_object(bx, world, shape, points, hull=False)
fig.colorbar(image, ax=bx, shrink=0.8)
# %%
start = int(cells[(steps / best).argmax()]) if bool(success.any()) else int(cells[0])
display(render.render_episode(world, shape, start, "tabular_single (greedy)", policy))

# %% [markdown]
# ## Random objects
#
# `tabular_random.pt` learned with the same state on a new random object every episode (world.md §9: it barely
# learns). On held-out random cases, next to the greedy heuristic, the random policy and the oracle:

# %%
learned, _ = compare.load_learned({"tabular": str(RANDOM)}, {"tabular"})
result = compare.compare(draw_cases(learned["tabular"][1], 48, seed=2024), learned, progress=False)
print(compare.format_table(result.rows))

# %% [markdown]
# ## Explore: any object, coverage mask, camera and start cell
#
# Left: $\max_\text{move} Q(s, \text{move}, \theta)$ of the table for the chosen camera $\theta$ in every cell,
# and the greedy action; right: the greedy episode from the start cell, beginning with the chosen points
# covered. The paper's state holds no coverage mask, so the mask changes only the episode (the table reads
# the same entries whatever is covered); $a$, $b$ and $c$ move the object and with it the distance bins
# $\hat d$ the table is read at. First a static figure (what a reader without a kernel sees), then the live
# controls (they need a running kernel: `jupyter lab notebooks/`).


# %%
def table_q(state):
    # the table's action values [B, A] for states of the paper's kind
    return q[paper_index(world, state)]


half = [i <= 4 for i in range(11)]
display(explorer_figure(world, table_q, policy, shape, half, camera=2, start_cell=95, label=Path(SINGLE).name))

# %%
explorer(world, table_q, policy, label=Path(SINGLE).name, shape=shape, start_cell=95)
