"""The joint optimum as a demonstrator of two cameras: optimal joint actions of visited team states, labelled
episodes, and DQfD's large-margin loss on the team's summed Q (team.md §6).

A team state (cells c0, c1, coverage m) is worth, without agent-agent collisions after this step, the fewest T
for which the uncovered targets split into two parts that agent 0 and agent 1 each cover within T steps on their
own (team.md §2's relaxation, the joint optimum on every held-out case). Agent j covers a set S from cell c in
``E[c, S]`` steps, and ``E[c, S]`` is the single-agent oracle's distance ``D[c, every point but S]`` (covering S
from nothing is reaching full coverage from "everything but S covered"), so the single-agent tables of
``deepcov.learners.dqn.expert.OracleTables`` hold all of it. A joint action (a0, a1) is optimal when no agent
collides this step and the rest is coverable in the fewest steps T':

    T'(a0, a1) = min over S of max(E[d0, S \\ v0], E[d1, (need \\ S) \\ v1]),

d_j, v_j the cell and view of a_j, S over the subsets of the uncovered targets ``need``. T' <= t is a boolean
matrix product over S ([A, 2^P] by [2^P, A]), tried for t = 0, 1, ... until some joint action meets it.
"""

from __future__ import annotations

import torch

from deepcov.learners.dqn.expert import UNREACHABLE, Demonstrations, OracleTables, margin_loss
from deepcov.sim.observations import get_builder
from deepcov.sim.oracle import seen_bits
from deepcov.sim.team import TeamWorld, observe
from deepcov.sim.world import World

MAX_AGENTS = 2  # the labels' cost grows as A^K 2^((K - 1) P): two agents only


def _agent_moves(world: World, tables: OracleTables, obj: torch.Tensor, cell: torch.Tensor):
    """Per agent and action: the cell where it ends, whether it hits the object, and its view's bits
    ([B, K, A] each)."""
    cams = world.config.n_cameras
    dest = tables.next_cell[obj[:, None], cell]  # [B, K, 9]
    hit = tables.collided[obj[:, None], cell]
    view = tables.bits[obj[:, None, None], dest]  # [B, K, 9, cams]
    return dest.repeat_interleave(cams, -1), hit.repeat_interleave(cams, -1), view.flatten(2)


def joint_optimal_actions(
    world: World, tables: OracleTables, obj: torch.Tensor, cell: torch.Tensor, mask: torch.Tensor, chunk: int = 32
) -> torch.Tensor:
    """bool [B, A, A]: the optimal joint actions of two agents at cells ``cell`` [B, 2] with coverage bitmask
    ``mask`` [B] on the tables' objects ``obj`` [B] (none where the targets are out of reach; module doc)."""
    if cell.shape[1] != MAX_AGENTS:
        raise ValueError(f"the joint demonstrator labels teams of {MAX_AGENTS} agents (got {cell.shape[1]})")
    out = [
        _joint_chunk(world, tables, obj[s : s + chunk], cell[s : s + chunk], mask[s : s + chunk])
        for s in range(0, len(obj), chunk)  # chunks bound the memory (~A 2^P int64 a state)
    ]
    a = world.config.n_actions
    return torch.cat(out) if out else torch.zeros(0, a, a, dtype=torch.bool, device=cell.device)


def _joint_chunk(world: World, tables: OracleTables, obj, cell, mask) -> torch.Tensor:
    p = world.config.n_points
    full = (1 << p) - 1
    dest, hit, view = _agent_moves(world, tables, obj, cell)  # [B, 2, A]
    need = tables.targets[obj] & ~mask  # [B]
    subsets = torch.arange(1 << p, device=cell.device)
    parts = torch.stack([need[:, None] & subsets, need[:, None] & ~subsets], 1)  # [B, 2, M]: each agent's part
    left = parts[:, :, None, :] & ~view[..., None]  # [B, 2, A, M] what remains of its part after this step
    steps = tables.dist[obj[:, None, None, None], dest[..., None], full & ~left]  # [B, 2, A, M] E[d, left]
    forbidden = hit[:, 0, :, None] | hit[:, 1, None, :]  # into the object
    d0, d1 = dest[:, 0, :, None], dest[:, 1, None, :]
    c0, c1 = cell[:, 0, None, None], cell[:, 1, None, None]
    forbidden = forbidden | (d0 == d1) | ((d0 == c1) & (d1 == c0))  # the same cell, or a swap (team.md §1)
    optimal = torch.zeros_like(forbidden)
    open_ = torch.ones(len(obj), dtype=torch.bool, device=cell.device)
    reachable = steps.masked_fill(steps == UNREACHABLE, 0)
    last = int(reachable.amax()) if reachable.numel() else 0  # no larger t meets more: the rest is out of reach
    for t in range(last + 1):
        if not bool(open_.any()):
            break
        idx = open_.nonzero().squeeze(1)
        within = (steps[idx] <= t).float()  # [b, 2, A, M]
        joint = torch.bmm(within[:, 0], within[:, 1].transpose(1, 2)) > 0  # [b, A, A]: some split meets t
        joint &= ~forbidden[idx]
        found = joint.flatten(1).any(-1)
        optimal[idx[found]] = joint[found]
        open_[idx[found]] = False
    return optimal


@torch.no_grad()
def play_labelled(
    team: TeamWorld,
    tables: OracleTables,
    net,
    observation: str,
    episodes: int,
    eps: float,
    horizon: int,
    gen,
    label,
    demonstrate,
    teammates: str = "ordered",
):
    """The demonstrators' episode loop: team episodes on the tables' objects (random starts), every step
    ``label(obj, state, live)`` -> (labels [B, ...], has [B] bool: the state has some, aux) and the demonstrator's
    actions ``demonstrate(obj, state, aux, keep)`` -> [B, K] (``net`` None) or the greedy team of ``net``
    (obs [B, K, D] -> Q [B, K, A]), each agent's action random with probability ``eps``, for at most ``horizon``
    steps or until a state has no labels (nothing can finish from it in time). Returns the observations [N, K, D]
    and labels of every visited state that has some (``gen``: a CPU generator); ``teammates``: the observation's
    teammate encoding (``deepcov.sim.team.observe``)."""
    world = team.world
    build, device, a = get_builder(observation), world.device, world.config.n_actions
    obj = torch.randint(0, len(tables.shapes), (episodes,), generator=gen).to(device)
    state = team.reset(shapes=tables.shapes[obj])
    alive = torch.ones(episodes, dtype=torch.bool, device=device)
    xs, ys = [], []
    for _ in range(min(horizon, world.config.max_steps)):
        labels, has, aux = label(obj, state, alive.nonzero().squeeze(1))
        obs = observe(world, state, build, teammates)
        keep = alive & has
        xs.append(obs[keep])
        ys.append(labels[keep])
        alive = keep  # a state without labels ends its episode here
        chosen = demonstrate(obj, state, aux, keep) if net is None else net(obs).argmax(-1)
        random = torch.randint(0, a, chosen.shape, generator=gen).to(device)
        explore = (torch.rand(chosen.shape, generator=gen) < eps).to(device)
        step = team.step(state, torch.where(explore, random, chosen))
        state, alive = step.state, alive & ~step.done
        if not alive.any():
            break
    return torch.cat(xs), torch.cat(ys)


def play(
    team: TeamWorld,
    tables: OracleTables,
    net,
    observation: str,
    episodes: int,
    eps: float,
    horizon: int,
    gen,
    teammates: str = "ordered",
):
    """``play_labelled`` with the joint optimum's labels: optimal joint actions bool [N, A, A]; the demonstrator
    draws one uniformly among them."""
    world = team.world
    device, a = world.device, world.config.n_actions

    def label(obj, state, live):
        optimal = torch.zeros(len(obj), a, a, dtype=torch.bool, device=device)
        seen = seen_bits(state.covered[live])
        optimal[live] = joint_optimal_actions(world, tables, obj[live], state.cell[live], seen)
        return optimal, optimal.flatten(1).any(-1), optimal

    def demonstrate(obj, state, optimal, keep):
        weights = optimal.flatten(1).float() + (~keep).float()[:, None]  # a dead or hopeless state: anything
        pick = torch.multinomial(weights.cpu(), 1, generator=gen).squeeze(1).to(device)
        return torch.stack([pick // a, pick % a], 1)

    return play_labelled(team, tables, net, observation, episodes, eps, horizon, gen, label, demonstrate, teammates)


class TeamDemonstrations(Demonstrations):
    """``deepcov.learners.dqn.expert.Demonstrations`` for a team of two: the oracle's tables for a pool of objects
    and the team states labelled on them (observations [N, K, D], optimal joint actions bool [N, A, A]);
    ``demonstrate`` labels the joint optimum's own episodes, ``play_learner(net)`` a network's greedy team on the
    next chunk of objects (DAgger), at most ``max_learner_states`` of those kept (the oldest go first)."""

    def __init__(
        self,
        world: World,
        n_agents: int,
        observation: str,
        objects: int,
        gen: torch.Generator,
        teammates: str = "ordered",
        **kw,
    ):
        if n_agents != MAX_AGENTS:
            raise ValueError(f"expert demonstrations label teams of {MAX_AGENTS} agents (world.agents: {n_agents})")
        self.team, self.teammates = TeamWorld(world, n_agents), teammates
        super().__init__(world, observation, objects, gen, **kw)

    def _label(self, tables: OracleTables, net, episodes: int, eps: float, horizon: int):
        return play(self.team, tables, net, self.observation, episodes, eps, horizon, self.gen, self.teammates)

    def loss(self, net, batch_size: int, margin: float, gen: torch.Generator | None = None) -> torch.Tensor:
        """The large-margin loss on ``batch_size`` labelled states drawn uniformly (by ``gen``, a CPU generator):
        on the team's Q, the sum of the agents' (VDN's), so that its argmax, each agent's own, is a jointly
        optimal action."""
        obs, optimal = self.states()
        pick = torch.randint(0, len(obs), (batch_size,), generator=gen).to(obs.device)
        q = net(obs[pick])  # [b, 2, A]
        team_q = q[:, 0, :, None] + q[:, 1, None, :]
        return margin_loss(team_q.flatten(1), optimal[pick].flatten(1), margin)
