"""The oracle as an expert: exact Q* of visited states, labelled episodes, and DQfD's large-margin loss.

``OracleTables`` holds ``oracle.solve``'s fewest steps D[cell, coverage mask] for a batch of objects;
``state_q_values`` reads Q*(s, a) of any state from them (world.md §7 with gamma = 1); ``play`` runs episodes
on those objects and labels every visited state; ``Demonstrations`` keeps the tables of a pool of objects and the
states labelled on them (the oracle's own episodes, then a learner's); ``margin_loss`` is the supervised loss of Deep
Q-learning from Demonstrations (Hester et al., 2018) that the DQN adds to its TD loss (``expert`` settings).
Grid kinematics only (the oracle is exact there).
"""

from __future__ import annotations

import time

import torch
from tqdm import tqdm

from deepcov.sim.observations import get_builder
from deepcov.sim.oracle import seen_bits, solve
from deepcov.sim.world import World, coverable_points
from deepcov.util.seeding import stream_seed

UNREACHABLE = 255  # D stored as uint8; solve's -1 (not coverable within max_steps) becomes this


class OracleTables:
    """The oracle's tables for a batch of objects: what ``state_q_values`` needs, in memory ~0.2 MB per object.
    The moves are the world's lattice moves (``World.lattice_moves``): the grid's, or in the continuous-action world
    the lattice moves whose segments keep off the object (continuous.md §3)."""

    def __init__(self, world: World, shapes: torch.Tensor):
        self.shapes = shapes
        obj = world.objects(world.as_objects(shapes))
        table = world.visibility_table(obj["points"])  # [n, C, K, P]
        free = obj["free"]
        targets = coverable_points(table, free)  # world.md §7: the coverable points must be covered
        self.collided, self.next_cell = world.lattice_moves(obj)  # [n, C, 9] each
        dist = solve(world, table, free, targets, next_cells=self.next_cell)  # int16 [n, C, M], -1: out of reach
        self.dist = dist.masked_fill(dist < 0, UNREACHABLE).to(torch.uint8)
        self.bits = seen_bits(table)  # [n, C, K]
        self.targets = seen_bits(targets)  # [n]


def state_q_values(world: World, tables: OracleTables, obj: torch.Tensor, cell: torch.Tensor, mask: torch.Tensor):
    """Q*(s, a) [B, A] (gamma = 1, reward units) of states: object index ``obj``, ``cell``, covered bitmask ``mask``.

    Equals ``oracle.optimal_q_values`` at those states, except that an action after which full coverage is out of
    reach within max_steps gets the value of taking max_steps more steps (a large finite penalty, not -inf)."""
    c = world.config
    dest = tables.next_cell[obj, cell]  # [B, 9]
    after = mask[:, None, None] | tables.bits[obj[:, None], dest]  # [B, 9, K]
    togo = tables.dist[obj[:, None, None], dest[:, :, None], after].long()  # [B, 9, K]
    togo = togo.masked_fill(togo == UNREACHABLE, c.max_steps)
    left = tables.targets[obj] & ~mask
    remaining = (left[:, None] >> torch.arange(c.n_points, device=left.device) & 1).sum(-1)  # [B] targets left
    collided = tables.collided[obj, cell]  # [B, 9]
    q = -c.w1 * (1 + togo) - c.w2 * collided[:, :, None] + c.w3 * remaining[:, None, None]
    return q.reshape(len(obj), -1).to(world.dtype)


@torch.no_grad()
def play(world: World, tables: OracleTables, net, observation: str, episodes: int, eps: float, horizon: int, gen):
    """Episodes on the tables' objects (random starts) acting greedily on ``net`` (None: on Q*), a fraction ``eps``
    of actions random, for at most ``horizon`` steps (a poor policy's loops would fill the data otherwise).
    Returns the observations [N, D] and Q* [N, A] of every state visited before the end. ``gen``: a CPU generator."""
    build = get_builder(observation)
    device = world.device
    obj = torch.randint(0, len(tables.shapes), (episodes,), generator=gen).to(device)
    state = world.reset(shapes=tables.shapes[obj])
    alive = torch.ones(episodes, dtype=torch.bool, device=device)
    xs, ys = [], []
    for _ in range(min(horizon, world.config.max_steps)):
        q = state_q_values(world, tables, obj, state.cell, seen_bits(state.covered))
        obs = build(world, state)
        xs.append(obs[alive])
        ys.append(q[alive])
        greedy = (q if net is None else net(obs)).argmax(-1)
        random = torch.randint(0, world.config.n_actions, (episodes,), generator=gen).to(device)
        explore = (torch.rand(episodes, generator=gen) < eps).to(device)
        step = world.step(state, torch.where(explore, random, greedy))
        state, alive = step.state, alive & ~step.done
        if not alive.any():
            break
    return torch.cat(xs), torch.cat(ys)


def optimal_actions(q_star: torch.Tensor) -> torch.Tensor:
    """bool [B, A]: the actions of largest Q* in each state (ties are all optimal)."""
    return q_star == q_star.amax(-1, keepdim=True)


def draw_objects(world: World, n: int) -> torch.Tensor:
    """n objects as the world's episodes draw them, as inputs ``reset(shapes=...)`` takes: one of a fixed world's
    objects, or random bells. ValueError (one line) for a mix of object families, whose draws are not bells."""
    if world.fixed:
        pick = torch.randint(len(world.fixed_inputs), (n,), generator=world.generator, device=world.device)
        return world.fixed_inputs[pick]
    if not world.config.bells_only:
        raise ValueError("oracle demonstrations draw bells or a fixed world's objects, not a mix of families")
    return world.sample_shapes(n)


class Demonstrations:
    """The oracle's tables for a pool of objects and the states labelled on them so far (observations [N, D], their
    optimal actions bool [N, A]).

    The pool is ``objects`` objects drawn by ``draw_objects`` (``world``'s generator draws them and every episode's
    start), solved ``chunk`` at a time (~0.2 MB of tables per object stay in memory). ``demonstrate`` labels the
    oracle's own episodes on every object; ``play_learner(net)`` those of a network's greedy episodes on the next
    chunk of objects (DAgger: the states its own mistakes lead to, labelled by the oracle). ``gen`` (a CPU
    generator) draws the episodes' objects and random actions; ``progress(n)`` is called after each chunk is solved
    with its number of objects. At most ``max_learner_states`` of the learners' states are kept (the oldest go
    first, as in a replay buffer; None: all); the oracle's own always stay. ``tables``: another pool's solved
    tables to share (``objects`` is then not read)."""

    def __init__(
        self,
        world: World,
        observation: str,
        objects: int,
        gen: torch.Generator,
        chunk: int = 256,
        progress=None,
        max_learner_states: int | None = None,
        tables: list[OracleTables] | None = None,
    ):
        self.world, self.observation, self.gen = world, observation, gen
        self.max_learner_states = max_learner_states
        self.tables = [] if tables is None else tables  # given: another team size's, on the same objects
        for start in range(0, objects if tables is None else 0, chunk):
            self.tables.append(OracleTables(world, draw_objects(world, min(chunk, objects - start))))
            if progress is not None:
                progress(len(self.tables[-1].shapes))
        self._obs: list[torch.Tensor] = []
        self._optimal: list[torch.Tensor] = []
        self.oracle_states = 0  # the first states, the oracle's own episodes'
        self.learner_plays = 0  # chunks a learner has played on

    def _label(self, tables: OracleTables, net, episodes: int, eps: float, horizon: int):
        """Observations and optimal actions of the states of ``episodes`` episodes on ``tables``' objects."""
        x, q = play(self.world, tables, net, self.observation, episodes, eps, horizon, self.gen)
        return x, optimal_actions(q)

    def _play(self, net, chunk: int, episodes_per_object: int, eps: float, horizon: int) -> int:
        tables = self.tables[chunk]
        x, optimal = self._label(tables, net, len(tables.shapes) * episodes_per_object, eps, horizon)
        self._obs.append(x)
        self._optimal.append(optimal)
        return len(x)

    def demonstrate(self, episodes_per_object: int, eps: float, horizon: int) -> int:
        """The oracle's episodes, ``episodes_per_object`` per object; returns the number of states labelled."""
        for chunk in range(len(self.tables)):
            self._play(None, chunk, episodes_per_object, eps, horizon)
        self.oracle_states = len(self.states()[0])
        return self.oracle_states

    def play_learner(self, net, episodes_per_object: int, eps: float, horizon: int) -> int:
        """``net``'s greedy episodes on the next chunk of objects, its states labelled; returns their number."""
        chunk = self.learner_plays % len(self.tables)
        self.learner_plays += 1
        n = self._play(net, chunk, episodes_per_object, eps, horizon)
        obs, optimal = self.states()
        extra = len(obs) - self.oracle_states - (self.max_learner_states or len(obs))
        if extra > 0:
            keep = torch.cat([torch.arange(self.oracle_states), torch.arange(self.oracle_states + extra, len(obs))])
            self._obs, self._optimal = [obs[keep.to(obs.device)]], [optimal[keep.to(obs.device)]]
        return n

    def states(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Every labelled state so far: observations [N, D] and optimal actions bool [N, A]."""
        if len(self._obs) > 1:  # joined once after each play, not at every sample
            self._obs, self._optimal = [torch.cat(self._obs)], [torch.cat(self._optimal)]
        return self._obs[0], self._optimal[0]

    def loss(self, net, batch_size: int, margin: float, gen: torch.Generator | None = None) -> torch.Tensor:
        """The large-margin loss on ``batch_size`` labelled states drawn uniformly (by ``gen``, a CPU generator,
        or by the default generator of the states' device)."""
        obs, optimal = self.states()
        device = gen.device if gen is not None else obs.device
        pick = torch.randint(0, len(obs), (batch_size,), generator=gen, device=device).to(obs.device)
        return margin_loss(net(obs[pick]), optimal[pick], margin)

    def state_dict(self, states: bool = True) -> dict:
        """What a resumed run cannot rebuild from the seed: the generators and, with ``states``, the learners'
        labelled states (without them a resumed run keeps the oracle's states only; they can take 100 MB)."""
        obs, optimal = self.states()
        keep = slice(self.oracle_states, None if states else self.oracle_states)
        return dict(
            obs=obs[keep].clone(),
            optimal=optimal[keep].clone(),
            learner_plays=self.learner_plays,
            world_rng=self.world.generator.get_state(),
            gen=self.gen.get_state(),
        )

    def load_state_dict(self, state: dict) -> None:
        obs, optimal = self.states()
        self._obs = [torch.cat([obs[: self.oracle_states], state["obs"].to(obs.device)])]
        self._optimal = [torch.cat([optimal[: self.oracle_states], state["optimal"].to(optimal.device)])]
        self.learner_plays = int(state["learner_plays"])
        self.world.generator.set_state(state["world_rng"])
        self.gen.set_state(state["gen"])


def oracle_demonstrations(config, device, world_class=World) -> tuple[Demonstrations | None, float]:
    """The oracle's demonstrations of a run's ``expert`` settings (or None) and the seconds they took. Their objects
    and starts come from a world of their own (``world_class``: the grid ``World``, or the continuous-action world),
    seeded from the run's seed, so a resumed run rebuilds the same ones and the training world's stream is untouched."""
    e = config.settings.expert
    if not e.objects:
        return None, 0.0
    t0 = time.perf_counter()
    world = world_class(config.world, device, seed=stream_seed(config.seed, "demonstrations"))
    gen = torch.Generator().manual_seed(stream_seed(config.seed, "pretraining"))
    with tqdm(total=e.objects, unit="object", dynamic_ncols=True, desc="oracle demonstrations") as bar:
        demos = Demonstrations(
            world,
            config.settings.env.observation,
            e.objects,
            gen,
            progress=bar.update,
            max_learner_states=getattr(e, "max_learner_states", None),
        )
    demos.demonstrate(e.episodes_per_object, e.eps, e.horizon)
    return demos, time.perf_counter() - t0


def margin_loss(q: torch.Tensor, optimal: torch.Tensor, margin: float) -> torch.Tensor:
    """DQfD's large-margin loss, mean over states: max_a [Q(s, a) + l(a)] - max_(a optimal) Q(s, a), l(a) = 0 for
    an optimal action and ``margin`` otherwise. Zero exactly when every other action is valued at least ``margin``
    below the best optimal one; it ranks, and leaves the values' level to the TD loss."""
    best_optimal = q.masked_fill(~optimal, float("-inf")).amax(-1)
    return ((q + margin * (~optimal).to(q.dtype)).amax(-1) - best_optimal).mean()


def pretrain(net, demos: Demonstrations, e, lr: float, seed: int) -> float:
    """``e.pretrain_steps`` Adam steps (their own) on ``demos``' large-margin loss alone (``e``: the ``expert``
    settings), before the first frame, as DQfD's pretraining phase: the first greedy policy already ranks the
    oracle's actions first. Its own generator draws the states, so the run's random stream is the one without it.
    Returns the seconds it took."""
    if not e.pretrain_steps:
        return 0.0
    t0 = time.perf_counter()
    gen = torch.Generator().manual_seed(seed)
    optim = torch.optim.Adam(net.parameters(), lr=lr)
    for _ in tqdm(range(e.pretrain_steps), unit="step", dynamic_ncols=True, desc="pretraining on the oracle"):
        loss = e.weight * demos.loss(net, e.batch_size, e.margin, gen)
        optim.zero_grad()
        loss.backward()
        optim.step()
    return time.perf_counter() - t0
