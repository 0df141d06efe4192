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
# # 01 · The world and the ray tracer
#
# The coverage world (the paper's setup): a 20 m × 20 m workspace of 10 × 10 cells, an
# object shaped like a bell curve $f(x) = a\,e^{-(x-b)^2/2c^2}$ standing on the ground, 11 boundary points
# to cover, a camera with a 40° field of view and 10 m range at five rotations, and 5 rays per view whose
# last hit decides what is visible. This notebook draws objects across the paper's ranges, the sensor
# model, occlusion, and the oracle's optimal plan.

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

from matplotlib import patheffects

from deepcov.figures import render
from deepcov.sim import draw, oracle
from deepcov.sim.cases import draw_cases
from deepcov.sim.config import WorldConfig
from deepcov.sim.world import World

world = World(WorldConfig(dtype="float64"), seed=0)
c = world.config
print(
    f"workspace {c.workspace:g} m, {c.grid}x{c.grid} cells of {c.cell_size:g} m, {c.n_points} points, "
    f"cameras {c.cameras_deg} deg, FOV {c.fov_deg:g} deg, range {c.range_m:g} m, {c.n_rays} rays, "
    f"{c.n_actions} actions (9 moves x {c.n_cameras} cameras)"
)

# %% [markdown]
# ## Objects across the paper's ranges
#
# Random objects draw $a \sim U[1, 18]$, $b \sim U[5, 15]$, $c \sim U[1, 4]$. The 11 points are spread
# uniformly in arc length over $[b - 3c, b + 3c]$ (clipped to the workspace); the segments join consecutive
# points and close with the base chord. Cells whose centre lies in the convex hull of the points (red)
# collide. A red × marks a point no free cell and camera can cover.

# %%
shapes = [(8, 8, 2), (18, 10, 1), (1, 10, 4), (12, 5, 1.5), (12, 15, 3), (17, 12, 4)]
shape_t = torch.tensor(shapes, dtype=torch.float64)
obj = world.objects(shape_t)
cover = world.coverable(obj["points"], obj["free"])
fig, axes = plt.subplots(2, 3, figsize=(13, 8.6), layout="constrained")
for ax, shape, pts, free, ok in zip(axes.flat, shapes, obj["points"], obj["free"], cover):
    draw.draw_cells(ax, world, free)
    draw.draw_object(ax, world, shape, pts)
    draw.draw_points(ax, pts, crossed=~ok)
    ax.set_title(f"(a, b, c) = {shape}: {int(free.sum())} free cells, {int(ok.sum())}/11 coverable", fontsize=9)

# %%
# 500 random objects from the paper's ranges: how much room they leave, and whether every point is coverable
sample = World(WorldConfig(), seed=1).reset(batch_size=500)
ok = world.coverable(sample.points.double(), sample.free).all(-1)
print(
    f"free cells: mean {sample.free.sum(-1).float().mean():.1f}, min {int(sample.free.sum(-1).min())}, "
    f"max {int(sample.free.sum(-1).max())}; objects with an uncoverable point: {int((~ok).sum())} of 500"
)

# %% [markdown]
# ## The sensor model (the paper's Fig. 1 and 4)
#
# Left: the FOV triangle $F_t = Q(\theta) F_o + x_t$ at the five camera rotations $\theta \in \{-85, -42.5, 0,
# 42.5, 85\}$° with its five rays, each running from the FOV base to the sensor. Right: a view where the
# object blocks rays: a ray sees only the segment it hits last (closest to the sensor), so points inside the
# FOV behind the near flank are occluded (×); covered points are ringed.

# %%
display(draw.sensor_figure(world, (8, 8, 2)))

# %% [markdown]
# ## What each cell sees
#
# The visibility table holds, for every cell centre and camera, the points covered from there
# (`World.visibility_table`, `[C, K, P]`). Left: the most points one view from each free cell covers.
# Right: from how many (free cell, camera) views each point can be covered — the points low on the flanks
# are the hard ones. Below, the best single view: the rays stop at the last segment they hit, so the far
# flank stays hidden however wide the FOV.

# %%
shape = (8.0, 8.0, 2.0)
obj = world.objects(torch.tensor([shape], dtype=torch.float64))
points, free = obj["points"][0], obj["free"][0]
table = world.visibility_table(obj["points"])[0]  # [C, K, P] bool
fig, (left, right) = plt.subplots(1, 2, figsize=(12, 5), layout="constrained")
image = render.draw_cell_values(
    left,
    world,
    table.sum(-1).amax(-1).double(),
    free,
    cmap="magma",
    label="most points covered by one view from each cell",
)
draw.draw_object(left, world, shape, points, hull=False)
fig.colorbar(image, ax=left, shrink=0.8)
views = (table & free[:, None, None]).sum((0, 1))
right.bar(range(11), views.numpy(), color="tab:blue")
right.set_xticks(range(11), [f"p{k}" for k in range(11)])
right.set_ylabel("(free cell, camera) views covering the point")
right.set_title("how often each point of (8, 8, 2) can be seen", fontsize=9)
score = torch.where(free[:, None], table.sum(-1), -1)  # [C, K] points covered by each free view
best_cell, best_camera = divmod(int(score.argmax()), world.config.n_cameras)
print(
    f"best single view: cell {best_cell}, camera {world.config.cameras_deg[best_camera]:g}° covers "
    + ", ".join(f"p{k}" for k in range(11) if table[best_cell, best_camera, k])
)

# %%
display(draw.scene_figure(world, shape, cell=best_cell, camera=best_camera, labels=False))

# %% [markdown]
# ## The oracle: fewest steps to cover every point
#
# `deepcov.sim.oracle` solves the grid episode exactly by dynamic programming over (cell, coverage mask),
# $2^{11}$ masks per cell. For (8, 8, 2) world.md §9 expects 88 free start cells, a mean of 5.42 steps,
# minimum 4 and maximum 8.

# %%
steps = oracle.optimal_steps(world, torch.tensor([shape], dtype=torch.float64))[0]  # [C], -1 colliding
ok = steps[free].double()
print(f"{int(free.sum())} free start cells: optimum mean {ok.mean():.2f}, min {int(ok.min())}, max {int(ok.max())}")
fig, ax = plt.subplots(figsize=(6, 5), layout="constrained")
image = render.draw_cell_values(
    ax, world, steps.double(), free, cmap="viridis_r", label="oracle's fewest steps from each start cell, (8, 8, 2)"
)
draw.draw_object(ax, world, shape, points, hull=False)
for cell in free.nonzero().squeeze(1).tolist():
    x, y = world.cell_centres[cell].tolist()
    ax.text(
        x,
        y,
        str(int(steps[cell])),
        ha="center",
        va="center",
        fontsize=7,
        path_effects=[patheffects.withStroke(linewidth=2, foreground="white")],
    )
fig.colorbar(image, ax=ax, shrink=0.8)
# %% [markdown]
# One optimal plan, drawn as in the paper's Fig. 6: agent states numbered and coloured by time, each point
# coloured by the step that first covered it, the FOV and rays of every step that covered something.

# %%
start = 95
plan = oracle.optimal_plan(world, shape, start)
print(f"{len(plan)} steps:", "; ".join(render.action_name(world, a) for a in plan))
display(render.render_episode(world, shape, start, "oracle's optimal plan"))

# %% [markdown]
# ## The optimum over random objects
#
# Held-out cases (random objects with every point coverable, random free start cells), as `deepcov compare
# --shapes N --seed S` draws them. Random objects need more steps than (8, 8, 2) on average.

# %%
cases = draw_cases(WorldConfig(), 48, seed=7)
best = oracle.case_optimal_steps(world, cases.objects, cases.start_cells)
print(f"48 random cases: optimum mean {best.double().mean():.2f}, min {int(best.min())}, max {int(best.max())}")
fig, ax = plt.subplots(figsize=(6, 3), layout="constrained")
ax.hist(best.numpy(), bins=range(int(best.min()), int(best.max()) + 2), color="tab:blue", rwidth=0.9)
ax.set_xlabel("fewest steps")
ax.set_ylabel("cases")
