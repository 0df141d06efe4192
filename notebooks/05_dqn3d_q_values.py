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
# # 05 · The 3D DQN: what it looks at, its Q-values, an episode
#
# `checkpoints/dqn3d.pt` is a double DQN trained on 112 meshes of the seven 3D families (`configs/dqn3d.yaml`,
# with greedy next-best-view as a demonstrator in training only: a large-margin loss on its labelled states beside
# the TD loss); it acts alone. Its input is not the mesh: for each of the 126 actions (7 moves × 3 pan changes ×
# 3 tilt changes × 2 zooms, [world3d.md](../docs/world3d.md) §5) it reads the look-ahead features of
# `deepcov.sim3d.observations` — the targets that action's pose newly sees, whether its move collides, what
# the cells around its destination could still see, how far the nearest useful cell is — and three state-wide
# features (the targets left, the steps taken, the best gain of any action). One head, shared by every action,
# turns an action's features into its value; so nothing in the network depends on one mesh or its size.
#
# Values are shown in the world's reward units ($-1$ a step, $-100$ a collision, $+2$ a new target, discounted by
# the run's $\gamma$): the network's outputs divided by `reward_scale`.
#
# The checkpoint to explore is the parameter below (`runs/NAME/checkpoint.pt` for your own run); the cases are the
# first `N_CASES` of the shipped 3D held-out cases (one per family for 7), and `CASE` is the one whose episode is
# drawn. Run it with `jupyter lab notebooks/`: the controls at the end step through the episode in 3D.

# %% tags=["parameters"]
DQN3D = "checkpoints/dqn3d.pt"  # a 3D DQN checkpoint (deepcov train configs/dqn3d.yaml)
CASES = "world3d/heldout"  # a 3D cases file, or the name of a shipped one
N_CASES = 7  # the first cases of it (the held-out file cycles through the 7 families)
CASE = 3  # the case whose episode is drawn (an index into those)

# %%
import os
import time
import warnings
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import torch
from IPython.display import display

# %matplotlib inline
plt.rcParams["figure.dpi"] = 100
warnings.filterwarnings("ignore", category=DeprecationWarning)
ROOT = next(p for p in [Path.cwd(), *Path.cwd().parents] if (p / "pyproject.toml").is_file())
os.chdir(ROOT)  # checkpoints/ paths are relative to the repository root
torch.set_num_threads(1)
tic = time.perf_counter()

from deepcov.eval.scoring3d import run_episodes
from deepcov.figures import render3d
from deepcov.learners import checkpoint_config, policy_for_checkpoint
from deepcov.runs import shipped
from deepcov.runs.checkpoints import load_checkpoint
from deepcov.sim3d import draw
from deepcov.sim3d.cases import build_cases, read_cases
from deepcov.sim3d.observations import ACTION_FEATURES, STATE_FEATURES, layout
from deepcov.sim3d.planners import CoverThenTour, GreedyNBV, try_actions
from deepcov.sim3d.world import State3D

data = load_checkpoint(shipped.resolve_checkpoint(DQN3D))  # a file, or the shipped one it names
config = checkpoint_config(data)
s = config.settings
world_config, cases = read_cases(shipped.resolve_cases(CASES))
built = build_cases(cases[:N_CASES], world_config, "score", cache=True)  # family scenes from the disk cache
world, c = built.world, built.world.config
policy = policy_for_checkpoint(data, world)  # GreedyQ3D: argmax of its Q-values
look = policy.look  # the observation: Lookahead(world)
scale = s.loss.reward_scale
print(
    f"{DQN3D}: {data['frames']} frames, hidden {s.model.hidden}, head {s.model.head}, gamma {s.loss.gamma}, "
    f"reward_scale {scale}; {len(built)} cases: {', '.join(built.names)}"
)

kept = data.get("validation")  # a final checkpoint's validation (of the network it keeps)
if kept:
    ratio = kept["ratio_to_greedy"]
    print(
        f"validation: success {kept['success_rate']:.3f}, "
        f"steps / greedy's {'-' if ratio is None else f'{ratio:.3f}'}, collisions {kept['collisions']:.3f}"
    )


def q_values(state):
    # the network's action values [B, 126], in reward units
    return policy.q_values(world, state).double() / scale


MOVES = ("stay", "+x", "-x", "+y", "-y", "+z", "-z")
PANS = ("", ", pan +45°", ", pan -45°")
TILTS = ("", ", tilt up", ", tilt down")


def action_name(a):
    move, pan, tilt, zoom = (int(v) for v in world.decode_action(torch.tensor([a])))
    return f"{MOVES[move]}{PANS[pan]}{TILTS[tilt]}, {c.fovs_deg[zoom]:g}° view"


def rollout(start, act):
    # every case's episode under act, all at once: the states before each step while the episode runs
    # (one State3D [N]), the case of each, and the fraction covered after every step [T + 1, B]
    state, seen, case, fraction = start, [], [], [torch.zeros(start.batch_size)]
    done = torch.zeros(start.batch_size, dtype=torch.bool)
    for _ in range(c.max_steps):
        live = (~done).nonzero().squeeze(1)
        seen.append(state.index(live))
        case.append(live)
        out = world.step(state, act(world, state))
        done |= out.done
        state = out.state
        fraction.append(world.fraction_covered(state))
        if bool(done.all()):
            break
    states = State3D(*(torch.cat([getattr(x, f) for x in seen]) for f in State3D.__dataclass_fields__))
    return states, torch.cat(case), torch.stack(fraction)


states, case_of, _ = rollout(built.start, policy)
glob_index, act_index = layout(c)["glob"], layout(c)["act"]  # where the features lie in an observation
print(f"the DQN's episodes visit {states.batch_size} states over the {len(built)} cases")

# %% [markdown]
# ## 1. What the network looks at
#
# The observation of one state of the drawn case's episode (the first from step 3 on where some action sees a
# new target): the three state-wide features, then the features of the actions it values most (all counts over
# the targets still unseen, R; `gain_abs` over 16; `to_useful` over 8 moves), beside greedy next-best-view's
# score of each action (`new targets`: how many unseen targets its pose sees) and the network's $Q$.

# %%
obs_all = look(states)  # every state's observation [N, 3 + 126 * 11]
on_case = (case_of == CASE).nonzero().squeeze(1)  # the drawn case's states, in the order of its steps
sees = obs_all[:, glob_index[STATE_FEATURES.index("best_gain")]] > 0  # some action sees a new target
one = states.index(on_case[(states.steps[on_case] >= 3) & sees[on_case]][:1])
obs = look(one)[0]
moved, gain, collided = try_actions(world, one)
q = q_values(one)[0]
display(pd.DataFrame({"value": obs[glob_index].numpy()}, index=list(STATE_FEATURES)).T.round(3))
features = pd.DataFrame(obs[act_index].numpy(), columns=list(ACTION_FEATURES))
features.insert(0, "new targets", gain[0].numpy())
features.insert(0, "Q", q.numpy())
features.index = [action_name(a) for a in range(c.n_actions)]
greedy_choice = int(GreedyNBV()(world, one)[0])
shown = [*q.argsort(descending=True)[:8].tolist(), greedy_choice, *q.argsort()[:2].tolist()]
print(
    f"{built.names[CASE]}, step {int(one.steps[0])}: {int(gain[0].amax())} new targets at most; the DQN picks "
    f"{action_name(int(q.argmax()))!r}, greedy next-best-view {action_name(greedy_choice)!r} "
    "(below: the DQN's eight best, greedy's choice, the DQN's two worst)"
)
display(features.iloc[list(dict.fromkeys(shown))].round(3))

# %% [markdown]
# All 126 actions of that state, ordered by the network's value (left: the best), and every feature they carry
# (dark: 0; bright: the column's largest).

# %%
order = q.argsort(descending=True)
ranked = obs[act_index][order].numpy()
fig, (ax, bx) = plt.subplots(2, 1, figsize=(12, 5.4), sharex=True, height_ratios=[1, 2.2], layout="constrained")
ax.plot(q[order].numpy(), "k.-", lw=0.8, ms=3)
ax.set_ylabel("Q (reward units)")
ax.set_title(f"{built.names[CASE]}, step {int(one.steps[0])}: the 126 actions by the DQN's value", fontsize=10)
span = ranked.max(0, keepdims=True)
bx.imshow((ranked / np.where(span > 0, span, 1)).T, aspect="auto", cmap="magma", interpolation="nearest")
bx.set_yticks(range(len(ACTION_FEATURES)), ACTION_FEATURES)
bx.set_xlabel("actions, by Q (best first)")
plt.show()

# %% [markdown]
# Which features its choices depend on, over every state of its episodes on the seven cases (permutation
# importance): each action feature in turn is shuffled among the 126 actions of every state (so it no longer
# tells the actions apart, but keeps its values), each state feature among the states; the bar is the share of
# states whose greedy action changes.


# %%
@torch.no_grad()
def choice_changes(obs_all, seed=0):
    generator = torch.Generator().manual_seed(seed)
    chosen = policy.net(obs_all).argmax(-1)
    n = obs_all.shape[0]
    out = {}
    for k, name in enumerate(ACTION_FEATURES):
        x = obs_all.clone()
        cols = act_index[:, k]
        shuffle = torch.rand(n, c.n_actions, generator=generator).argsort(-1)  # one permutation per state
        x[:, cols] = x[:, cols].gather(1, shuffle)
        out[name] = float((policy.net(x).argmax(-1) != chosen).double().mean())
    for k, name in enumerate(STATE_FEATURES):
        x = obs_all.clone()
        x[:, glob_index[k]] = x[torch.randperm(n, generator=generator), glob_index[k]]
        out[f"state: {name}"] = float((policy.net(x).argmax(-1) != chosen).double().mean())
    return pd.Series(out)


changes = 100 * choice_changes(obs_all)
fig, ax = plt.subplots(figsize=(9, 3.6), layout="constrained")
ax.bar(changes.index, changes.to_numpy(), color=["tab:blue"] * len(ACTION_FEATURES) + ["tab:gray"] * 3)
ax.set_ylabel("greedy action changes (% of states)")
ax.tick_params(axis="x", rotation=45)
print(", ".join(f"{k} {v:.1f} %" for k, v in changes.items()))

# %% [markdown]
# ## 2. Its Q-values against greedy's immediate gain
#
# Greedy next-best-view ranks the actions by the targets their pose newly sees (colliding ones excluded); the
# network ranks them by $Q$. Below, for four states along the drawn case's episode, $Q$ against that gain for
# all 126 actions (red ×: the move collides), the DQN's choice ★ and greedy's ○, and the rank correlation
# (Spearman) of the two over the actions that do not collide.


# %%
def spearman(x, y):
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 2 or x.std() == 0 or y.std() == 0:
        return float("nan")  # no ranking to compare (every action of the state sees as much)
    return float(pd.Series(x).rank().corr(pd.Series(y).rank()))


q_all = q_values(states)
_, gain_all, collided_all = try_actions(world, states)
greedy_all = GreedyNBV()(world, states)
dqn_all = q_all.argmax(-1)
ranked_states = on_case[sees[on_case]]  # the drawn case's states where some action sees something new
picks = ranked_states[torch.linspace(0, len(ranked_states) - 1, 4).round().long()]
fig, axes = plt.subplots(1, 4, figsize=(15, 3.8), layout="constrained")
for ax, i in zip(axes, picks.tolist()):
    g, qq, hit = gain_all[i].double(), q_all[i], collided_all[i]
    jitter = 0.25 * (torch.rand(c.n_actions, generator=torch.Generator().manual_seed(i)) - 0.5)
    ax.scatter((g + jitter)[~hit], qq[~hit], s=9, alpha=0.6)
    ax.scatter((g + jitter)[hit], qq[hit], s=14, marker="x", color="tab:red")
    for a, marker in ((int(dqn_all[i]), "*"), (int(greedy_all[i]), "o")):
        ax.scatter(
            float(g[a]),
            float(qq[a]),
            s=160,
            marker=marker,
            facecolors="none" if marker == "o" else "gold",
            edgecolors="black",
            zorder=5,
        )
    seen = float(world.fraction_covered(states.index(torch.tensor([i])))[0])
    ax.set_title(
        f"step {int(states.steps[i])}, {seen:.0%} seen: Spearman {spearman(g[~hit], qq[~hit]):.2f}", fontsize=9
    )
    ax.set_xlabel("new targets the action's pose sees")
axes[0].set_ylabel("DQN Q(s, a) (reward units)")
plt.show()

# %% [markdown]
# Over every state of its episodes on the seven cases: how often its choice is greedy's, how often it is an action
# of greedy's largest gain (gains tie often), what it gives up in immediate gain when it is not, and the rank
# correlation of $Q$ and gain (non-colliding actions), in the states where some action sees something new and in
# those where none does (there greedy walks to the nearest useful pose, and the network reads `to_useful` and
# `near_*`; the gains all tie at 0, so no rank correlation). "Goes nearest a useful cell": its action ends as few
# moves from a cell that sees something new as any non-colliding action does.

# %%
free = ~collided_all
best_gain = torch.where(free, gain_all, -1).amax(-1)
dqn_gain = gain_all.gather(1, dqn_all[:, None]).squeeze(1)
useful = obs_all[:, act_index[:, ACTION_FEATURES.index("to_useful")]]  # [N, 126]
best_near = torch.where(free, useful, torch.inf).amin(-1)
dqn_near = useful.gather(1, dqn_all[:, None]).squeeze(1)
rho = torch.tensor([spearman(gain_all[i][free[i]], q_all[i][free[i]]) for i in range(states.batch_size)])


def agreement(m):
    # the comparison over the states m [N] bool
    chose_collision = collided_all.gather(1, dqn_all[:, None]).squeeze(1)
    return {
        "states": int(m.sum()),
        "DQN picks greedy's action %": 100 * float((dqn_all == greedy_all)[m].double().mean()),
        "DQN picks a largest gain %": 100 * float((dqn_gain == best_gain)[m].double().mean()),
        "mean gain given up": float((best_gain - dqn_gain)[m].double().mean()),
        "mean Spearman(Q, gain)": float(rho[m].nanmean()) if bool((m & rho.isfinite()).any()) else None,
        "DQN goes nearest a useful cell %": 100 * float((dqn_near == best_near)[m].double().mean()),
        "DQN collides %": 100 * float(chose_collision[m].double().mean()),
    }


blind = best_gain == 0
summary = pd.DataFrame({"some action sees new targets": agreement(~blind), "no action does": agreement(blind)}).T
summary["states"] = summary["states"].astype(int)
display(summary.round(3))

# %% [markdown]
# Where the two choices differ with something to see, the states where the network gives up the most immediate
# gain, with what each choice's features say of what lies beyond it:

# %%
BEYOND = ("turn_best", "cell_best", "near_2", "to_useful")
differ = ((dqn_all != greedy_all) & ~blind).nonzero().squeeze(1)
worst = differ[(best_gain - dqn_gain)[differ].argsort(descending=True)[:6]]
rows = []
for i in worst.tolist():
    f = obs_all[i][act_index]
    for who, a in (("DQN", int(dqn_all[i])), ("greedy", int(greedy_all[i]))):
        row = {"case": built.names[int(case_of[i])], "step": int(states.steps[i]), "who": who}
        row.update({"action": action_name(a), "Q": float(q_all[i, a]), "new targets": int(gain_all[i, a])})
        row.update({k: float(f[a, ACTION_FEATURES.index(k)]) for k in BEYOND})
        rows.append(row)
display(pd.DataFrame(rows).round(3))

# %% [markdown]
# ## 3. Its episodes against greedy and cover-then-tour
#
# One episode per case for the DQN and greedy next-best-view (the steps of a successful episode; a failure is
# one that ran out of steps or cannot cover every target from its start), then the drawn case with
# cover-then-tour beside them: the fraction of the targets seen after each step.

# %%
results = {"DQN": run_episodes(built, policy), "greedy": run_episodes(built, GreedyNBV())}
table = pd.DataFrame(
    {
        name: [r["steps"] if r["success"] else f"failed ({r['fraction_covered']:.0%})" for r in res]
        for name, res in results.items()
    },
    index=built.names,
)
display(table)
both = [(d["steps"], g["steps"]) for d, g in zip(*results.values()) if d["success"] and g["success"]]
print(
    f"DQN solved {sum(r['success'] for r in results['DQN'])}/{len(built)}, greedy "
    f"{sum(r['success'] for r in results['greedy'])}/{len(built)}; on the {len(both)} both solved the DQN takes "
    f"{np.mean([d / g for d, g in both]):.3f} × greedy's steps"
    if both
    else "no case solved by both"
)

# %%
scene = int(built.start.scene[CASE])
pose = [int(v[CASE]) for v in (built.start.cell, built.start.pan, built.start.tilt, built.start.zoom)]
episodes = {
    name: render3d.record_episode(world, act, scene=scene, start=pose)
    for name, act in (("DQN", policy), ("greedy", GreedyNBV()), ("cover-then-tour", CoverThenTour()))
}
fig, ax = plt.subplots(figsize=(8, 4), layout="constrained")
for name, ep in episodes.items():
    fraction = (ep.covered & ep.targets).sum(1) / ep.targets.sum()
    ax.plot(fraction, ".-", ms=3, label=f"{name}: {ep.steps} steps" + ("" if ep.terminated else " (not finished)"))
ax.set_xlabel("step")
ax.set_ylabel("fraction of the targets seen")
ax.set_title(built.names[CASE], fontsize=10)
ax.legend()
plt.show()
print(f"{built.names[CASE]}: " + ", ".join(f"{name} {ep.steps} steps" for name, ep in episodes.items()))

# %% [markdown]
# ## 4. The DQN's episode in 3D
#
# The drawn case's episode: the mesh, the targets it saw (green) and missed (red), the camera's path coloured by
# time (start: the black square) and the view of every step that saw something new; then four moments of it (the
# camera, its frustum, the targets seen so far in green, the rest white).

# %%
ep = episodes["DQN"]
display(render3d.episode_figure(world, ep, title=f"DQN on {built.names[CASE]}"))


# %%
def moment(ax, ep, t, view=draw.VIEW):
    sc = world.scenes[ep.scene]
    draw.draw_moment(
        ax,
        c,
        sc.mesh,
        sc.points,
        ep.covered[t],
        ep.targets,
        ep.poses[t],
        path=ep.positions[: t + 1],
        title=draw.moment_title(ep.name, t, ep.covered[t], ep.targets),
    )
    ax.view_init(*view)


fig = plt.figure(figsize=(16, 4.2), layout="constrained")
for k, t in enumerate(np.linspace(1, ep.steps, 4).round().astype(int)):
    moment(fig.add_subplot(1, 4, k + 1, projection="3d"), ep, int(t))
print(f"executed in {time.perf_counter() - tic:.0f} s")

# %% [markdown]
# What the numbers say (for `checkpoints/dqn3d.pt`: 467 584 frames, `configs/dqn3d.yaml` seed 0, validation
# success 0.953 at 0.966 × greedy's steps; the seven cases above):
#
# - **What it looks at.** In the arch state of section 1 its best five actions are the five `+x` moves that see
#   6 to 13 new targets, in the order of their gain, as greedy's would be; its first and greedy's choice both
#   see 13 (they tie and differ only in the tilt). Below them it orders the actions that see nothing by what lies
#   beyond: `to_useful` and `near_4` sort the rest of the table. Shuffled, the features that change its choice most
#   are whether the move stays in its cell (65.5 % of the states), the new targets in absolute terms
#   (`gain_abs`, 53.7 %), the state's best gain (43.8 %) and whether the move is blocked (41.4 %); `collided`
#   hardly (1.5 %), because nearly every action of these states is 0 there.
# - **Its Q-values against greedy's gain.** Where some action sees something new (135 of the 203 states) its
#   choice is an action of greedy's largest gain in 97.0 % of the states, giving up 0.037 targets a step on
#   average, though it is greedy's own action in only 45.9 % (gains tie often, and greedy takes the lowest
#   index). Over all 126 actions the rank correlation of $Q$ and the gain is modest (0.44 on average): past
#   the few best, its values follow what the cells beyond the action still see, not the view itself. Where no
#   action sees anything (68 states) its move ends as near a useful cell as any in 97.1 % of them. The biggest
#   disagreement: on the block at step 13 it takes a view of nothing (greedy's sees 2) to a cell within two moves
#   of which one pose sees 91 % of the targets left (`near_2` 0.909, against 0.091 after greedy's).
# - **Its episodes.** Both cover all seven cases; the DQN in 0.945 × greedy's steps (better on block,
#   courtyard, arch and blob, worse on tower, ring and house). On the arch: DQN 22 steps, cover-then-tour 25,
#   greedy 32; the DQN pulls ahead at step 10, while greedy stalls twice between views (near 60 % and 71 %).

# %% [markdown]
# ## Explore: step through the episodes
#
# The step slider (or ▶) moves the camera along the chosen policy's episode on the drawn case; elevation and
# azimuth turn the view. The controls need a running kernel (`jupyter lab notebooks/`).

# %%
import ipywidgets as w


def explorer3d(episodes):
    pick = w.Dropdown(options=list(episodes), description="policy")
    step = w.IntSlider(value=0, min=0, max=episodes[pick.value].steps, description="step", continuous_update=False)
    play = w.Play(value=0, min=0, max=step.max, interval=600)
    w.jslink((play, "value"), (step, "value"))
    elev = w.IntSlider(value=int(draw.VIEW[0]), min=-10, max=90, description="elevation", continuous_update=False)
    azim = w.IntSlider(value=int(draw.VIEW[1]), min=-180, max=180, description="azimuth", continuous_update=False)
    out = w.Output()

    def redraw(*_):
        ep = episodes[pick.value]
        step.max = play.max = ep.steps
        fig, ax = draw.frame_figure(560)
        moment(ax, ep, min(step.value, ep.steps), view=(elev.value, azim.value))
        ax.legend(handles=draw.legend_handles(), loc="upper right", fontsize=6, framealpha=0.85)
        with out:
            out.clear_output(wait=True)
            display(fig)

    for control in (pick, step, elev, azim):
        control.observe(redraw, names="value")
    redraw()
    return w.VBox([w.HBox([pick, play, step]), w.HBox([elev, azim]), out])


explorer3d(episodes)
