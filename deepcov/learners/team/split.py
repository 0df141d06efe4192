"""A demonstrator for teams of any size: the team's best split of the targets, each camera its best response to its
part (team.md §6, "K = 3 and K = 4").

A team state (cells c_1..c_K, coverage m) is worth, without agent-agent collisions, the fewest T for which the
uncovered targets ``need`` split into K parts that the agents each cover within T steps on their own (team.md §2's
relaxation), agent j covering S from cell c in ``E[c, S] = D[c, every point but S]`` steps of the single-agent
oracle's tables (``deepcov.learners.dqn.expert.OracleTables``). After one step, agent j's best for a part S is
``g_j[S] = min over its actions a of E[d_j(a), S \\ v_j(a)]`` (d, v: where a ends and what it sees; no move into
the object), which is ``E[c_j, S] - 1`` by the oracle's Bellman equation, and the team's is the min-max split

    t* = min over partitions (S_1..S_K) of need of max_j g_j[S_j],

a subset DP over the 3^P (mask, submask) pairs: ``V_1 = g_1``, ``V_j[m] = min_(s subset m) max(V_(j-1)[s],
g_j[m \\ s])``, linear in K (the joint demonstrator's labels cost A^K 2^((K-1) P)). Among the splits that meet t*,
the one of least total work (sum_j g_j[S_j], a min-plus DP over the same pairs; ties: the first in the pairs'
order) is the team's plan, and agent j's labels are its best responses to its part: the actions a (not into the
object) with ``E[d_j(a), S_j \\ v_j(a)] = g_j[S_j]`` (every action when its part is empty). Any combination of
labelled actions without an agent-agent collision leaves the rest coverable within t* steps, so it is a jointly
optimal action of the relaxation (for two agents, one of ``deepcov.learners.team.expert``'s labels; tested), and
following them reaches the relaxation's bound, the joint optimum where no collision forces a detour.
"""

from __future__ import annotations

import functools

import torch

from deepcov.learners.dqn.expert import UNREACHABLE, Demonstrations, OracleTables, margin_loss
from deepcov.learners.team.expert import play_labelled
from deepcov.sim.oracle import seen_bits
from deepcov.sim.team import TeamWorld
from deepcov.sim.team_oracle import _submask_pairs
from deepcov.sim.world import World

INF = 4096  # above any step count (int16: a sum of two stays below 2^15)


def part_costs(world: World, tables: OracleTables, obj, cell, mask):
    """The reference of ``best_after_step`` (its min over the actions not into the object). Per agent, action and
    part: ``e`` [B, K, A, M] long, the steps agent j needs after action a to cover
    what its view leaves of part S (S over every mask; UNREACHABLE and above: out of reach), and ``hit``
    [B, K, A] bool (moves into the object, never labelled)."""
    cams, p = world.config.n_cameras, world.config.n_points
    full = (1 << p) - 1
    dest = tables.next_cell[obj[:, None], cell].repeat_interleave(cams, -1)  # [B, K, A]
    hit = tables.collided[obj[:, None], cell].repeat_interleave(cams, -1)
    view = tables.bits[obj[:, None, None], tables.next_cell[obj[:, None], cell]].flatten(2)  # [B, K, A]
    subsets = torch.arange(1 << p, device=cell.device)
    left = subsets & ~view[..., None]  # [B, K, A, M]
    e = tables.dist[obj[:, None, None, None], dest[..., None], full & ~left].long()
    return e, hit


def best_split(g: torch.Tensor, need: torch.Tensor, p: int) -> tuple[torch.Tensor, torch.Tensor]:
    """The team's plan from each agent's best ``g`` [B, K, M] (steps after this step to cover a part) and the
    uncovered targets ``need`` [B]: t* [B] (the min-max split's value; UNREACHABLE or more: out of reach) and the
    parts [B, K] of the least-work split that meets it (module doc). Agents 2..K-1 fold over every (mask,
    submask) pair; the last agent and the way back only over the submasks of one mask (2^P, not 3^P)."""
    m_all, s_all, rest = _pairs(p)
    b, k, masks = g.shape
    g = g.clamp(max=INF).to(torch.int16)
    index = m_all.expand(b, -1)
    sub = torch.arange(masks, device=g.device)

    def fold(prev, cost, reduce):  # [B, M], [B, M] -> [B, M] over every (m, s) pair
        vals = reduce(prev[:, s_all], cost[:, rest])
        return torch.full((b, masks), INF, dtype=torch.int16, device=g.device).scatter_reduce(1, index, vals, "amin")

    def at(prev, cost, m, reduce):  # the values of every split (s, m \ s) of m [B], s [B, M] (repeats kept)
        s = m[:, None] & sub
        return reduce(prev.gather(1, s), cost.gather(1, m[:, None] & ~s)), s

    def add(x, y):
        return (x + y).clamp(max=INF)

    value = g[:, 0]
    for j in range(1, k - 1):
        value = fold(value, g[:, j], torch.maximum)
    t_star = at(value, g[:, k - 1], need, torch.maximum)[0].amin(1) if k > 1 else value.gather(1, need[:, None])[:, 0]
    h = g.masked_fill(g > t_star[:, None, None], INF)  # only parts within t*
    work = [h[:, 0]]
    for j in range(1, k - 1):
        work.append(fold(work[-1], h[:, j], add))
    parts = torch.zeros(b, k, dtype=torch.long, device=g.device)
    m = need.clone()
    rows = torch.arange(b, device=g.device)
    for j in range(k - 1, 0, -1):  # backwards: the first split of m of least work
        vals, s = at(work[j - 1], h[:, j], m, add)
        s = s[rows, vals.argmin(1)]
        parts[:, j] = m & ~s
        m = s
    parts[:, 0] = m
    return t_star.long(), parts


@functools.cache
def _pairs(p: int):
    return _submask_pairs.__wrapped__(p)  # every size kept (the joint optimum's cache holds 4)


def split_of_need(g: torch.Tensor, need: torch.Tensor, p: int) -> tuple[torch.Tensor, torch.Tensor]:
    """``best_split`` over the subsets of each state's ``need`` only: the states grouped by how many targets are
    uncovered (n), their g [B, K, 2^P] read at the 2^n subsets of need, the DP over 3^n pairs instead of 3^P, the
    parts mapped back to the targets' bits (tested equal to ``best_split``)."""
    b, k, _ = g.shape
    t_star = torch.zeros(b, dtype=torch.long, device=g.device)
    parts = torch.zeros(b, k, dtype=torch.long, device=g.device)
    bits = (need[:, None] >> torch.arange(p, device=g.device)) & 1  # [B, P]
    count = bits.sum(-1)
    for n in count.unique().tolist():
        if n == 0:
            continue  # nothing left: t* = 0, every part empty
        rows_all = (count == n).nonzero().squeeze(1)
        step = max(1, (1 << 21) // 3**n)
        for start in range(0, len(rows_all), step):
            rows = rows_all[start : start + step]
            pos = bits[rows].nonzero()[:, 1].reshape(len(rows), n)  # the uncovered targets' bits, in order
            sub = torch.arange(1 << n, device=g.device)
            expand = (((sub[None, :, None] >> torch.arange(n, device=g.device)) & 1) << pos[:, None, :]).sum(-1)
            small = g[rows].gather(2, expand[:, None, :].expand(-1, k, -1))  # [b, K, 2^n]
            t, part = best_split(small, torch.full((len(rows),), (1 << n) - 1, device=g.device), n)
            t_star[rows] = t
            parts[rows] = expand.gather(1, part)
    return t_star, parts


def split_labels(world: World, tables: OracleTables, obj, cell, mask, chunk: int = 16) -> torch.Tensor:
    """bool [B, K, A]: each agent's labelled actions at cells ``cell`` [B, K] with coverage bitmask ``mask`` [B]
    on the tables' objects ``obj`` [B] (module doc; none where the targets are out of reach)."""
    cost = split_costs(world, tables, obj, cell, mask, chunk)
    return (cost == cost.amin(-1, keepdim=True)) & (cost < UNREACHABLE)


def split_costs(world: World, tables: OracleTables, obj, cell, mask, chunk: int = 16) -> torch.Tensor:
    """long [B, K, A]: the steps agent j needs after action a to cover what it leaves of its part of the team's
    plan (INF for a move into the object; UNREACHABLE or more everywhere when the state is out of reach). Its
    least are the agent's labels."""
    out = [
        _costs_chunk(world, tables, obj[s : s + chunk], cell[s : s + chunk], mask[s : s + chunk])
        for s in range(0, len(obj), chunk)  # chunks bound the memory (~K A 2^P int64 a state)
    ]
    if out:
        return torch.cat(out)
    return torch.zeros(0, cell.shape[1], world.config.n_actions, dtype=torch.long, device=cell.device)


def best_after_step(world: World, tables: OracleTables, obj, cell) -> torch.Tensor:
    """g [B, K, M] long: the steps agent j needs after its best action to cover part S (S over every mask),
    ``E[c_j, S] - 1`` by the oracle's Bellman equation (0 for an empty part; UNREACHABLE where E is), so a table
    lookup and not a min over the actions (``part_costs``; tested equal)."""
    full = (1 << world.config.n_points) - 1
    subsets = torch.arange(full + 1, device=cell.device)
    e = tables.dist[obj[:, None, None], cell[..., None], full & ~subsets].long()  # [B, K, M] E[c_j, S]
    return torch.where(e >= UNREACHABLE, UNREACHABLE, (e - 1).clamp(min=0))


def _costs_chunk(world: World, tables: OracleTables, obj, cell, mask) -> torch.Tensor:
    cams, full = world.config.n_cameras, (1 << world.config.n_points) - 1
    g = best_after_step(world, tables, obj, cell)
    need = tables.targets[obj] & ~mask
    t_star, parts = split_of_need(g, need, world.config.n_points)
    moves = tables.next_cell[obj[:, None], cell]  # [B, K, 9]
    dest = moves.repeat_interleave(cams, -1)  # [B, K, A]
    hit = tables.collided[obj[:, None], cell].repeat_interleave(cams, -1)
    view = tables.bits[obj[:, None, None], moves].flatten(2)  # [B, K, A]
    left = parts[..., None] & ~view  # what each action leaves of the agent's part
    mine = tables.dist[obj[:, None, None], dest, full & ~left].long().masked_fill(hit, INF)  # [B, K, A]
    return torch.where((t_star < UNREACHABLE)[:, None, None], mine, mine.clamp(min=UNREACHABLE))


def pick_actions(cell, dest, cost, gen, tries: int = 16) -> torch.Tensor:
    """One action per agent [B, K]: a combination of labelled actions (least ``cost`` [B, K, A]) drawn uniformly
    (``gen``: a CPU generator) without two agents ending in the same cell or swapping, redrawn up to ``tries``
    times; where every draw collides, ``sequential_pick``. ``dest`` [B, K, A]: where each action ends."""
    b, k, a = cost.shape
    labels = cost == cost.amin(-1, keepdim=True)
    weights = labels.flatten(0, 1).float().cpu()
    other = ~torch.eye(k, dtype=torch.bool, device=cell.device)
    pick = torch.zeros(b, k, dtype=torch.long, device=cell.device)
    open_ = torch.ones(b, dtype=torch.bool, device=cell.device)
    for _ in range(tries):
        draw = torch.multinomial(weights, 1, generator=gen).reshape(b, k).to(cell.device)
        pick = torch.where(open_[:, None], draw, pick)
        d = dest.gather(2, pick[..., None]).squeeze(2)  # [B, K]
        same = (d[:, :, None] == d[:, None, :]) & other
        swap = (d[:, :, None] == cell[:, None, :]) & (cell[:, :, None] == d[:, None, :]) & other
        open_ = (same | swap).flatten(1).any(-1)
        if not bool(open_.any()):
            return pick
    pick[open_] = sequential_pick(cell[open_], dest[open_], cost[open_], gen)
    return pick


def sequential_pick(cell, dest, cost, gen) -> torch.Tensor:
    """One action per agent [B, K], the agents in order: each draws uniformly (``gen``: a CPU generator) among its
    labelled actions (least ``cost`` [B, K, A]) that neither end where an earlier agent ends nor swap with it; where
    none does, its least-cost such action (a best response to the earlier agents' moves). ``dest`` [B, K, A]:
    where each action ends."""
    b, k, a = cost.shape
    rows = torch.arange(b, device=cell.device)
    pick = torch.zeros(b, k, dtype=torch.long, device=cell.device)
    for j in range(k):
        conflict = torch.zeros(b, a, dtype=torch.bool, device=cell.device)
        for i in range(j):
            d_i = dest[rows, i, pick[:, i]]
            conflict |= (dest[:, j] == d_i[:, None]) | ((dest[:, j] == cell[:, i, None]) & (d_i == cell[:, j])[:, None])
        c = cost[:, j].masked_fill(conflict, 2 * INF)
        best = c == c.amin(-1, keepdim=True)
        draw = torch.multinomial(best.float().cpu(), 1, generator=gen).squeeze(1).to(cell.device)
        pick[:, j] = draw
    return pick


class SplitPolicy:
    """The split demonstrator as a team policy ``(team, state) -> [B, K]``, on the objects of ``tables`` in
    order (episode i on object i): a combination of labelled actions without an agent-agent collision, or where
    none is drawn, the agents in order, each its best action that does not collide with the earlier agents' moves
    (``pick_actions``)."""

    def __init__(self, tables: OracleTables, seed: int = 0):
        self.tables, self.gen = tables, torch.Generator().manual_seed(seed)

    def __call__(self, team, state) -> torch.Tensor:
        world = team.world
        obj = torch.arange(state.batch_size, device=state.cell.device)
        cost = split_costs(world, self.tables, obj, state.cell, seen_bits(state.covered))
        dest = self.tables.next_cell[obj[:, None], state.cell].repeat_interleave(world.config.n_cameras, -1)
        return pick_actions(state.cell, dest, cost, self.gen)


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
    """``deepcov.learners.team.expert.play_labelled`` with the split labels: each agent's best responses bool
    [N, K, A] (a state has labels when every agent has one); the demonstrator is ``pick_actions``."""
    world = team.world
    device, a = world.device, world.config.n_actions

    def label(obj, state, live):
        cost = torch.full((len(obj), team.n_agents, a), UNREACHABLE, dtype=torch.long, device=device)
        cost[live] = split_costs(world, tables, obj[live], state.cell[live], seen_bits(state.covered[live]))
        labels = (cost == cost.amin(-1, keepdim=True)) & (cost < UNREACHABLE)
        return labels, labels.any(-1).all(-1), cost

    def demonstrate(obj, state, cost, keep):
        dest = tables.next_cell[obj[:, None], state.cell].repeat_interleave(world.config.n_cameras, -1)
        return pick_actions(state.cell, dest, cost, gen)

    return play_labelled(team, tables, net, observation, episodes, eps, horizon, gen, label, demonstrate, teammates)


def split_margin_loss(q: torch.Tensor, labels: torch.Tensor, margin: float) -> torch.Tensor:
    """DQfD's large margin on each agent's own Q [b, K, A] for its labels [b, K, A], summed over the agents: zero
    exactly when every agent values its labelled actions ``margin`` above the others, so that the team's argmax
    (each agent's own) is a labelled combination."""
    return sum(margin_loss(q[:, j], labels[:, j], margin) for j in range(q.shape[1]))


class SplitDemonstrations(Demonstrations):
    """``deepcov.learners.dqn.expert.Demonstrations`` for a team of any size, labelled by the split demonstrator
    (observations [N, K, D], labels bool [N, K, A]); as ``deepcov.learners.team.expert.TeamDemonstrations``."""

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
        self.team, self.teammates = TeamWorld(world, n_agents), teammates
        super().__init__(world, observation, objects, gen, **kw)

    def _label(self, tables: OracleTables, net, episodes: int, eps: float, horizon: int):
        return play(self.team, tables, net, self.observation, episodes, eps, horizon, self.gen, self.teammates)

    def loss(self, net, batch_size: int, margin: float, gen: torch.Generator | None = None) -> torch.Tensor:
        obs, labels = self.states()
        pick = torch.randint(0, len(obs), (batch_size,), generator=gen).to(obs.device)
        return split_margin_loss(net(obs[pick]), labels[pick], margin)
