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
# `checkpoints/dqn.pt` is a DQN trained on a new random object every episode, with the oracle as a demonstrator
# in training only (`configs/dqn_fast_expert.yaml`: a large-margin loss on the oracle's labelled states beside
# the TD loss); it acts alone. Its input is
# the observation of `deepcov.sim.observations` (pose, last camera, coverage mask, $(a, b, c)$ and, for the
# shipped "after" kind, a one-step look-ahead of all 45 actions with the afterstate of each: the points still
# to cover and where they lie from where the action ends), its output 45 action values in *scaled* reward
# units (rewards are multiplied by `reward_scale` before learning). Below, values are divided by
# `reward_scale`, so they are in the world's reward units: $-1$ per step, $-100$ per collision, $+2$ per
# newly covered point, discounted by the run's $\gamma$.
#
# The checkpoint to explore is the parameter below: point it at your own run (`runs/NAME/checkpoint.pt`).
# "The three observations against Q*" compares the three shipped DQNs (`plain`, `points`, `after`) on the same
# states: what the plain network has and has not learned about geometry.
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

from deepcov.eval.scoring import evaluation_world
from deepcov.figures import render
from deepcov.figures.explore import explorer, explorer_figure
from deepcov.learners import checkpoint_config, policy_for_checkpoint
from deepcov.runs import shipped
from deepcov.runs.checkpoints import load_checkpoint
from deepcov.sim import draw, oracle
from deepcov.sim.cases import all_start_cases, draw_cases
from deepcov.sim.world import State

data = load_checkpoint(shipped.resolve_checkpoint(DQN))  # a file, or the shipped one it names
config = checkpoint_config(data)
s = config.settings
world = evaluation_world(config.world)
policy = policy_for_checkpoint(data, world)
print(
    f"{DQN}: {data['frames']} frames, observation {s.env.observation!r}, hidden {s.model.hidden}, "
    f"gamma {s.loss.gamma}, reward_scale {s.loss.reward_scale}"
)


def q_function(policy, reward_scale):
    # state -> a network's action values [B, A], in reward units
    @torch.no_grad()
    def q_values(state):
        return policy.net(policy.build(world, state)).double() / reward_scale

    return q_values


q_values = q_function(policy, s.loss.reward_scale)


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
        draw.draw_object(ax, world, shape, points, hull=False)
        draw.draw_points(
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
        draw.draw_object(ax, world, sh, state.points[0], hull=False)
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
def visited_states(shape, act=policy):
    # every state of act's episodes (act(world, state) -> actions [B]) from all free starts: one State [N]
    cases = all_start_cases(world, shape, uncoverable="score")  # every free start, as drawn
    state = world.reset(shapes=cases.objects.to(world.dtype), start_cell=cases.start_cells)
    seen = []
    for _ in range(world.config.max_steps):  # one step of all unfinished episodes per iteration
        seen.append(state)
        out = world.step(state, act(world, state))
        alive = (~out.done).nonzero().squeeze(1)
        if alive.numel() == 0:
            break
        state = out.state.index(alive)
    return concat(seen)


def concat(states):
    # one State from several
    return State(**{f: torch.cat([getattr(x, f) for x in states]) for f in State.__dataclass_fields__})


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
draw.draw_cells(ax, world, free_of(shape))
draw.draw_object(ax, world, shape, points, hull=False)
for action, colour in ((int(choice[i]), "tab:red"), (int(qstar[i].argmax()), "tab:green")):
    dest = world.step(one, torch.tensor([action])).state.position[0]
    draw.draw_view(ax, world, points, dest, action % world.config.n_cameras, colour=colour)
draw.draw_points(ax, points, colours=["0.55" if v else "white" for v in one.covered[0].tolist()])
ax.scatter(*one.position[0].tolist(), marker="*", s=300, color="black", zorder=9)
ax.set_title(f"worst visited state: regret {float(regret[i]):.2f} (red: DQN, green: optimal)", fontsize=9)
# %% [markdown]
# ## Over random shapes
#
# The same comparison of values over several random held-out objects: the mean error of $\max_a Q$ and how
# often the greedy action is optimal, on the distinct states of the DQN's own episodes from every free start
# (at most about 300 per object).

# %%
for sh in draw_cases(config.world, 4, seed=11).objects.tolist():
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
# ## The three observations against Q*
#
# The project ships three DQNs that differ by their input: `checkpoints/dqn_plain.pt` (`plain`: pose, last
# camera, coverage mask, $(a, b, c)$; a dueling MLP), `checkpoints/dqn_points.pt` (`points`: plain plus the 11
# boundary points relative to the agent, from the shape's closed form; the same MLP) and `checkpoints/dqn.pt`
# (`after`: plus the simulator's one-step look-ahead and afterstates; the `action_in` network). All three are
# scored on **the same states**: the distinct (cell, mask) states that the oracle's optimal episodes and the three
# networks' greedy episodes visit from every free start, on (8, 8, 2) and six random held-out objects. Where
# several episodes reach the same (cell, mask), the first visit's step count and last camera are kept (the
# oracle's first). States from which no episode within the time limit can cover everything ($Q^* = -\infty$)
# are left out.

# %%
import pandas as pd

OBSERVATIONS = {
    "plain": "checkpoints/dqn_plain.pt",
    "points": "checkpoints/dqn_points.pt",
    "after": "checkpoints/dqn.pt",
}
agents = {}  # observation -> (greedy policy, Q-function in reward units)
gammas = set()
for name, path in OBSERVATIONS.items():
    path = shipped.resolve_checkpoint(path)
    checkpoint = load_checkpoint(path)
    settings = checkpoint_config(checkpoint).settings
    assert settings.env.observation == name, f"{path} observes {settings.env.observation!r}"
    greedy = policy_for_checkpoint(checkpoint, world)
    agents[name] = (greedy, q_function(greedy, settings.loss.reward_scale))
    gammas.add(settings.loss.gamma)
    print(
        f"{path.name}: {checkpoint['frames']} frames, network {settings.model.network!r}, gamma {settings.loss.gamma}"
    )
(gamma,) = gammas  # one Q* serves all three: they were trained with the same discount
K = world.config.n_cameras
TESTS = ["optimal", "collides", "optimal move", "best camera there", "blank view"]


def scored_states(shape, table):
    # the distinct states of the oracle's and the three networks' episodes from every free start, Q* finite
    def optimal(world, state):
        return table[state.cell, bits(state.covered)].argmax(-1)

    visits = [visited_states(shape, optimal)] + [visited_states(shape, greedy) for greedy, _ in agents.values()]
    states = distinct(concat(visits))
    finite = torch.isfinite(table[states.cell, bits(states.covered)]).all(-1)
    return states.index(finite.nonzero().squeeze(1))


def action_tests(table, states):
    # Q* [B, A] and, for every state and action, the tests of TESTS [B, A] (bool)
    b, a = states.batch_size, 9 * K
    qstar = table[states.cell, bits(states.covered)]
    step = world.step(states.index(torch.arange(b).repeat_interleave(a)), torch.arange(a).repeat(b))
    new = step.state.n_new.view(b, 9, K)  # points each action covers for the first time
    v_star = qstar.amax(-1, keepdim=True)
    optimal = v_star - qstar < 1e-6
    most_new_optimal = torch.where(optimal, new.view(b, a), 0).amax(-1, keepdim=True)
    return qstar, {
        "optimal": optimal,
        "collides": step.collided.view(b, a),
        # the move is that of some optimal action (any camera)
        "optimal move": (v_star - qstar.view(b, 9, K).amax(-1) < 1e-6).repeat_interleave(K, 1),
        # no other camera from the same destination covers more new points
        "best camera there": (new == new.amax(-1, keepdim=True)).view(b, a),
        # the view covers nothing new although an optimal action would
        "blank view": (new.view(b, a) == 0) & (most_new_optimal > 0),
    }


def frame(**columns):
    return pd.DataFrame({k: v.numpy() if torch.is_tensor(v) else v for k, v in columns.items()})


def scores_on(obj):
    # one row per (agent, state) of one object: V*, the network's V, the regret and the tests of its greedy action
    table = oracle.optimal_q_values(world, obj, gamma=gamma)
    states = scored_states(obj, table)
    qstar, tests = action_tests(table, states)
    v_star = qstar.amax(-1)
    common = {
        "object": "({:.2f}, {:.2f}, {:.2f})".format(*obj),
        "points left": (states.targets & ~states.covered).sum(-1),
        "V*": v_star,
    }
    rows = []
    for name, (_, q) in agents.items():
        qn = q(states)
        chosen = qn.argmax(-1, keepdim=True)
        picked = {k: t.gather(1, chosen).squeeze(1).double() for k, t in tests.items()}
        regret = v_star - qstar.gather(1, chosen).squeeze(1)
        rows.append(frame(agent=name, **common, V=qn.amax(-1), regret=regret, **picked))
    # a uniformly random action, for reference: each test's share over all 45 actions
    rows.append(frame(agent="random action", **common, **{k: t.double().mean(-1) for k, t in tests.items()}))
    return rows


held_out = draw_cases(config.world, 6, seed=11).objects
objects = [(8.0, 8.0, 2.0)] + [tuple(sh) for sh in held_out.tolist()]
scores = pd.concat([r for obj in objects for r in scores_on(obj)], ignore_index=True)
nets = scores[scores.agent != "random action"]


def value_summary(g):
    return {
        "states": len(g),
        "mean |V - V*|": (g.V - g["V*"]).abs().mean(),
        "mean V - V*": (g.V - g["V*"]).mean(),
        "corr(V, V*)": g.V.corr(g["V*"]),
        "greedy optimal %": 100 * g.optimal.mean(),
        "mean regret": g.regret.mean(),
        "greedy collides %": 100 * g.collides.mean(),
    }


summary = pd.DataFrame({name: value_summary(g) for name, g in nets.groupby("agent", sort=False)}).T
summary["states"] = summary["states"].astype(int)
display(summary.round(3))
plain = scores[scores.agent == "plain"]
per_object = plain.groupby("object", sort=False).size().tolist()
print(f"corr(points left, V*) = {plain['points left'].corr(plain['V*']):.3f}; states per object: {per_object}")

# %%
fig, axes = plt.subplots(1, 3, figsize=(14, 4.6), sharex=True, sharey=True, layout="constrained")
lim = [float(min(nets.V.min(), nets["V*"].min())) - 1, float(max(nets.V.max(), nets["V*"].max())) + 1]
for ax, (name, g) in zip(axes, nets.groupby("agent", sort=False)):
    sc = ax.scatter(g["V*"], g.V, c=g["points left"], s=6, alpha=0.6, cmap="viridis", vmin=0, vmax=11)
    ax.plot(lim, lim, "k--", lw=0.8)
    ax.set_title(f"{name}: corr {g.V.corr(g['V*']):.3f}, mean |V - V*| {(g.V - g['V*']).abs().mean():.2f}", fontsize=10)
    ax.set_xlabel("oracle V*(s)")
axes[0].set_ylabel("network max_a Q(s, a)")
fig.colorbar(sc, ax=axes.tolist(), shrink=0.8, label="points left to cover")

# %% [markdown]
# ## What geometry the plain network has learned
#
# The tests of the greedy action, state by state, beside a uniformly random action (its share over all 45):
# does it **collide** (where the object is); is its **move** that of an optimal action (how far the points are and
# which way to go); is its camera the **best one at its own destination** (no other camera from there covers
# more new points: which view sees which points, occlusion included); is it a **blank view** — nothing new
# covered although an optimal action would cover something. Last column: how much of $V^*$ that the count of
# points left does not explain the network's value gets — the correlation of the two values' residuals after a
# linear fit on the points left (1: all of it).


# %%
def residual(y, x):
    slope, intercept = torch.linalg.lstsq(torch.stack([x, torch.ones_like(x)], 1), y[:, None]).solution[:, 0]
    return y - slope * x - intercept


def geometry_summary(g):
    row = {
        "collides %": 100 * g.collides.mean(),
        "optimal move %": 100 * g["optimal move"].mean(),
        "best camera there %": 100 * g["best camera there"].mean(),
        "blank view %": 100 * g["blank view"].mean(),
    }
    if g.V.notna().all():
        left, v, v_star = (torch.tensor(g[c].to_numpy(), dtype=torch.float64) for c in ("points left", "V", "V*"))
        row["corr beyond the count"] = float(
            torch.corrcoef(torch.stack([residual(v, left), residual(v_star, left)]))[0, 1]
        )
    return row


geometry = pd.DataFrame({name: geometry_summary(g) for name, g in scores.groupby("agent", sort=False)}).T
display(geometry.round(3))

# %% [markdown]
# The same tests split by how many points are left to cover (all objects together; grey: a random action).

# %%
by_left = 100 * scores.groupby(["agent", "points left"])[["optimal", "best camera there", "blank view"]].mean()
fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), sharex=True, layout="constrained")
for ax, (test, label) in zip(
    axes,
    [
        ("optimal", "greedy action optimal (%)"),
        ("best camera there", "best camera at its destination (%)"),
        ("blank view", "blank view where an optimal one covers (%)"),
    ],
):
    for name in [*agents, "random action"]:
        share = by_left.loc[name, test]
        ax.plot(share.index, share.to_numpy(), "o-", label=name, color="0.6" if name == "random action" else None)
    ax.set_xlabel("points left to cover")
    ax.set_ylabel(label)
    ax.set_ylim(0, 100)
axes[0].legend()
display(by_left.loc["plain"].T.round(1))

# %% [markdown]
# What the numbers say (2291 states over the seven objects, the same for all three networks; one training seed
# each, all three trained with the oracle as a demonstrator: plain and points 2.72 M frames each with a collision
# head, `after` 2.98 M in 30 minutes on two cores):
#
# - **What the plain network has learned.** Where the object is, nearly always: 0.2 % of its greedy actions
#   collide, against 6.8 % for a random action (and a collision that the state does not change repeats: a rare
#   one still ends an episode). How value falls as points get covered, and more: its $\max_a Q$ correlates 0.944
#   with $V^*$, against 0.638 for the count of points left alone, and 0.919 with the part of $V^*$ that the
#   count leaves unexplained (chiefly how far the remaining points are). Its values sit 0.9 reward units below
#   $V^*$ on average (points 1.6, after 2.3), in line with a DQN's value being roughly that of its own greedy
#   policy, which takes more steps than the optimum, and with the large-margin loss (weight 5 beside the TD
#   loss), which ranks the actions and leaves the values' level to the TD loss.
# - **Which view sees which of the remaining points, mostly.** Its move is an optimal one in 75 % of the states
#   (random 17 %, after 84 %), its camera the best one at its destination in 88 % (after 93 %), and 6.9 % of its
#   views cover nothing new where an optimal action would have (after 1.1 %, random 66 %). Its greedy action is
#   optimal in 63 % of the states (after 77 %) and loses 0.29 reward units per decision (after 0.04): the
#   mistakes it still makes are fewer than the rewards-only network's (optimal in 38 % of the states an earlier
#   version of this notebook scored, a different set) but not smaller, a collision among them now and then.
#   They are the plan of the tour more than the views: its greedy action is optimal in 91-99 % of the states
#   with one or two points left and in 47-62 % of those with eight or more.
# - **The boundary points** (their positions, no ray tracing) add little here: optimal in 66 % of the states,
#   optimal move 77 %, best camera at its destination 89 %, blank views 6.0 %, but a regret of 0.41 per
#   decision against plain's 0.29 (0.3 % of its greedy actions collide, plain's 0.2 %): it picks the best action
#   a little more often and loses more when it does not. Its values follow $V^*$ more closely than plain's
#   (correlation 0.973, 0.957 beyond the count, against 0.944 and 0.919).
# - **The look-ahead** (`after`) supplies the rest of the decisions: optimal in 77 % of the states, regret 0.039,
#   blank views 1.1 %, best camera at its destination 93 %. Its values are the furthest from $V^*$ (2.3 units
#   below on average, correlation 0.963, 0.938 beyond the count), and further than the earlier, rewards-only
#   `after` network's (correlation 0.993 in an earlier version of this notebook): the large-margin loss ranks
#   the actions and leaves the values' level to the TD loss, which this network's ranking serves better than its
#   calibration.
#
# ("Best camera at its destination" is true whenever no camera covers anything new from there, which is why a
# random camera scores 45 % overall and more once few points are left; the blank-view test does not have that
# floor.)

# %% [markdown]
# ## Explore: any object, coverage mask, camera and start cell
#
# Left: $\max_\text{move} Q(s, \text{move}, \theta)$ for the chosen camera $\theta$ with the agent in every
# cell, the chosen points covered and no camera yet, and the greedy action; right: the greedy episode from the
# start cell, beginning with those points covered. First a static figure (what a reader without a kernel
# sees), then the live controls (they need a running kernel: `jupyter lab notebooks/`).

# %%
half = [i <= 4 for i in range(11)]
display(
    explorer_figure(world, q_values, policy, (10.0, 10.0, 2.5), half, camera=2, start_cell=95, label=Path(DQN).name)
)

# %%
explorer(world, q_values, policy, label=Path(DQN).name, shape=(10.0, 10.0, 2.5), start_cell=95)
