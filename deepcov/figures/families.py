"""Drawing the shape families: a few random objects of each, as the world draws them (``deepcov.sim.objects``)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
from matplotlib.figure import Figure  # noqa: E402

from deepcov.sim.config import WorldConfig
from deepcov.sim.objects import FAMILIES  # noqa: E402
from deepcov.sim.world import World  # noqa: E402

COLOURS = ("#1f77b4", "#d62728", "#2ca02c")


def families_figure(config: WorldConfig | None = None, per_family: int = 3, seed: int = 0) -> Figure:
    """One panel per family: ``per_family`` random objects (closed polygon and points) on the workspace,
    drawn by a world whose mix is that family alone (the k-th family's world seeded ``seed + k``)."""
    config = config or WorldConfig()
    cols = 5
    rows = -(-len(FAMILIES) // cols)
    fig = Figure(figsize=(3 * cols, 3 * rows), layout="constrained")
    w = config.workspace
    for k, name in enumerate(FAMILIES):
        ax = fig.add_subplot(rows, cols, k + 1)
        mix = {"families": {name: 1.0}, "shapes": None, "points": None}
        world = World(config.model_copy(update=mix), seed=seed + k)
        state = world.reset(batch_size=per_family)
        for pts, colour in zip(state.points.double().numpy(), COLOURS, strict=False):
            ring = list(pts) + [pts[0]]
            ax.fill([p[0] for p in ring], [p[1] for p in ring], color=colour, alpha=0.12)
            ax.plot([p[0] for p in ring], [p[1] for p in ring], color=colour, lw=1.2)
            ax.scatter(pts[:, 0], pts[:, 1], color=colour, s=10, zorder=3)
        ax.set_xlim(0, w)
        ax.set_ylim(0, w)
        ax.set_aspect("equal")
        ax.set_xticks([0, w / 2, w])
        ax.set_yticks([0, w / 2, w])
        ax.set_title(name, fontsize=10)
    return fig
