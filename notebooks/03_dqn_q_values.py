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
# # 03 · The DQN's Q-values
#
# `checkpoints/dqn.pt` is a double DQN trained on a new random object every episode. Its input is
# the observation of `deepcov.observations` (pose, last camera, coverage mask, $(a, b, c)$ and, for the
# shipped "after" kind, a one-step look-ahead of all 45 actions with the afterstate of each: the points still
# to cover and where they lie from where the action ends), its output 45 action values in *scaled* reward
# units (rewards are multiplied by `reward_scale` before learning). Below, values are divided by
# `reward_scale`, so they are in the world's reward units: $-1$ per step, $-100$ per collision, $+2$ per
# newly covered point, discounted by the run's $\gamma$.
#
# The checkpoint to explore is the parameter below: point it at your own run (`runs/NAME/checkpoint.pt`).
# Run it with `jupyter lab notebooks/`; the controls under "Explore" redraw the values for any object,
# coverage mask, camera and start cell.

# %% tags=["parameters"]
DQN = "checkpoints/dqn.pt"  # a DQN checkpoint (deepcov train configs/dqn_*.yaml)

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

from deepcov import compare, oracle, plots, render, shipped
from deepcov.evaluation import all_start_cases, evaluation_world
from deepcov.explore import explorer, explorer_figure
from deepcov.learners import checkpoint_config, policy_for_checkpoint
from deepcov.runs import load_checkpoint
from deepcov.world import State

DQN = shipped.resolve(DQN)
data = load_checkpoint(DQN)
config = checkpoint_config(data)
s = config.settings
world = evaluation_world(config.world)
policy = policy_for_checkpoint(data, world)
print(
    f"{DQN}: {data['frames']} frames, observation {s.env.observation!r}, hidden {s.model.hidden}, "
    f"gamma {s.loss.gamma}, reward_scale {s.loss.reward_scale}"
)


@torch.no_grad()
def q_values(state):
    # the network's action values [B, A], in reward units
    return policy.net(policy.build(world, state)).double() / s.loss.reward_scale


def bits(covered):
    return (covered.long() << torch.arange(covered.shape[-1])).sum(-1)


def free_of(shape):
    return world.objects(torch.tensor([shape], dtype=world.dtype))["free"][0]


# %% [markdown]
# ## Q-value maps for one shape and coverage mask, per camera angle
#
# The agent is put in every cell of (8, 8, 2) with nothing covered (as after reset). Each panel: for one
# camera angle $\theta$, $\max_\text{move} Q(s, \text{move}, \theta)$; the last panel: $\max_a Q$ and the
# greedy action (arrow along the move, coloured by the camera).


# %%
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
        image = render.draw_cell_values(
            axes[cam],
            world,
            per_camera[:, cam],
            free,
            vmin=lo,
            vmax=hi,
            label=f"θ = {world.config.cameras_deg[cam]:g}°",
        )
    render.draw_cell_values(axes[k], world, q.amax(-1), free, vmin=lo, vmax=hi, label="max Q, greedy action")
    render.draw_cell_actions(axes[k], world, q.argmax(-1), free)
    for ax in axes:
        plots.draw_object(ax, world, shape, points, hull=False)
        plots.draw_points(
            ax, points, colours=["0.25" if v else "white" for v in covered.tolist()], numbers=False, size=18
        )
        ax.set_xticks([])
        ax.set_yticks([])
    fig.colorbar(image, ax=axes.tolist(), shrink=0.8, label="Q (reward units)")
    fig.suptitle(
        f"{title} (covered points dark; arrow colours: camera -85° red, -42.5° orange, 0° green, "
        "42.5° blue, 85° purple)",
        fontsize=10,
    )
    return fig


shape = (8.0, 8.0, 2.0)
empty = torch.zeros(11, dtype=torch.bool)
camera_maps(shape, empty, title="(8, 8, 2), nothing covered")
# %% [markdown]
# With the left flank already covered (grey points) the values over the left half drop — nothing is left to
# gain there — and the greedy arrows turn towards the uncovered right flank.

# %%
left_done = torch.tensor([i <= 5 for i in range(11)])
camera_maps(shape, left_done, camera=2, t=4, title="(8, 8, 2), p0–p5 covered, last camera 0°, t = 4")
# %% [markdown]
# ## How the maps move as a, b, c change
#
# $\max_a Q$ with nothing covered, changing one parameter at a time from (8, 8, 2): the height $a$, the
# centre $b$, the width $c$. The high-value region follows the object.

# %%
rows = {
    "a": [(3, 8, 2), (8, 8, 2), (16, 8, 2)],
    "b": [(8, 6, 2), (8, 10, 2), (8, 14, 2)],
    "c": [(8, 10, 1), (8, 10, 2.5), (8, 10, 4)],
}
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


# %% [markdown]
# ## The DQN's values against the oracle's true values
#
# For a fixed object the oracle computes the true optimal action values $Q^*(\text{cell}, \text{mask}, a)$ by
# value iteration (`oracle.optimal_q_values`, with the DQN's $\gamma$, in reward units). With $\gamma = 1$,
# $Q^*(s, a) = -w_1 (1 + D(s')) - w_2 [\text{collided}] + w_3 |\text{points left}|$: minus the fewest
# steps to go, plus 2 for every point still to cover. We compare on the states the DQN's own greedy episodes
# visit from every free start of (8, 8, 2) (the network also sees the step count and the last camera; both
# are taken from the episode).


# %%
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
print(
    f"{len(v_net)} distinct visited (cell, mask) states: mean V_net - V* = {(v_net - v_star).mean():.2f} "
    f"(mean |V_net - V*| {(v_net - v_star).abs().mean():.2f}, correlation {corr:.3f}); greedy action optimal in "
    f"{(regret < 1e-6).double().mean():.1%} of them, mean regret {regret.mean():.2f}"
)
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
bx.set_ylabel("DQN Q(s, a)")
# %% [markdown]
# A constant offset between the network's values and the true ones does not change what the agent does:
# the greedy action depends only on how the actions of one state are ordered. The *regret* — the true value
# lost by taking the network's greedy action instead of the best one, $V^*(s) - Q^*(s, a_\text{DQN})$, about
# one step per unit — measures that ordering, state by state.
#
# ## Where it errs
#
# The visited states whose greedy action loses the most reward against the oracle's best action; the worst
# one drawn: covered points grey, the agent ★, the DQN's chosen view in red and the optimal one in green.

# %%
order = regret.argsort(descending=True)[:5]
for i in order.tolist():
    a, b = int(choice[i]), int(qstar[i].argmax())
    print(
        f"cell {int(states.cell[i]):3d}, t {int(states.t[i]):2d}, covered {int(states.covered[i].sum()):2d}/11: "
        f"DQN {render.action_name(world, a)} (Q* {float(qstar[i, a]):6.2f}, Q {float(qnet[i, a]):6.2f}), "
        f"best {render.action_name(world, b)} (Q* {float(v_star[i]):6.2f}), regret {float(regret[i]):.2f}"
    )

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
ax.set_title(f"worst visited state: regret {float(regret[i]):.2f} (red: DQN, green: optimal)", fontsize=9)
# %% [markdown]
# ## Over random shapes
#
# The same comparison of values over several random held-out objects: the mean error of $\max_a Q$ and how
# often the greedy action is optimal, on the distinct states of the DQN's own episodes from every free start
# (at most about 300 per object).

# %%
shapes, _ = compare.draw_cases(config.world, 4, seed=11)
for sh in shapes.tolist():
    st = distinct(visited_states(tuple(sh)))
    sub = st.index(torch.arange(0, st.batch_size, max(1, st.batch_size // 300)))
    qn = q_values(sub)
    qs = oracle.optimal_q_values(world, tuple(sh), gamma=s.loss.gamma)[sub.cell, bits(sub.covered)]
    fin = torch.isfinite(qs).all(-1)
    qn, qs = qn[fin], qs[fin]
    rg = qs.amax(-1) - qs.gather(1, qn.argmax(-1, keepdim=True)).squeeze(1)
    print(
        f"({sh[0]:5.2f}, {sh[1]:5.2f}, {sh[2]:4.2f}): {len(qn):4d} states, mean |V_net - V*| "
        f"{(qn.amax(-1) - qs.amax(-1)).abs().mean():6.2f}, greedy optimal {(rg < 1e-6).double().mean():6.1%}"
    )

# %% [markdown]
# ## Explore: any object, coverage mask, camera and start cell
#
# Left: $\max_\text{move} Q(s, \text{move}, \theta)$ for the chosen camera $\theta$ with the agent in every
# cell, the chosen points covered and no camera yet, and the greedy action; right: the greedy episode from the
# start cell, beginning with those points covered. First a static figure (what a reader without a kernel
# sees), then the live controls (they need a running kernel: `jupyter lab notebooks/`).

# %%
half = [i <= 4 for i in range(11)]
display(explorer_figure(world, q_values, policy, (10.0, 10.0, 2.5), half, camera=2, start_cell=95, label=DQN.name))

# %%
explorer(world, q_values, policy, label=DQN.name, shape=(10.0, 10.0, 2.5), start_cell=95)
