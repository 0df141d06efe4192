"""A disk cache of family scenes: a mesh's visibility table takes seconds to trace and never changes for the
same family, seed, targets and world, so a training run's meshes are traced once per machine.

The cache lives in ``$DEEPCOV_CACHE/scenes3d`` (default ``~/.cache/deepcov``; ``DEEPCOV_CACHE=off`` turns it
off). An entry is named by a hash of everything the scene depends on (the family, seed, target count, the
world's settings and this format's version); it is written atomically, and one that cannot be read is traced
again and overwritten.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import torch

from deepcov.sim3d.config import World3DConfig
from deepcov.sim3d.mesh import Mesh
from deepcov.sim3d.scene import Scene

VERSION = 1


def cache_dir() -> Path | None:
    root = os.environ.get("DEEPCOV_CACHE", "")
    if root.lower() == "off":
        return None
    return Path(root or Path.home() / ".cache" / "deepcov") / "scenes3d"


def key(family: str, seed: int, config: World3DConfig) -> str:
    text = json.dumps([VERSION, family, seed, config.model_dump(mode="json")], sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def cached_scene(family: str, seed: int, config: World3DConfig, build: Callable[[], Scene], device=None) -> Scene:
    """The scene of (family, seed) in ``config``'s world: from the cache (moved to ``device``), else ``build()``
    and stored."""
    root = cache_dir()
    if root is None:
        return build()
    path = root / f"{key(family, seed, config)}.pt"
    if path.exists():
        try:
            return _load(path, device)
        except Exception:  # a truncated or foreign file: traced again below
            pass
    scene = build()
    _store(scene, path)
    return scene


def _store(scene: Scene, path: Path) -> None:
    from deepcov.sim3d.world import pack

    data = dict(
        vertices=scene.mesh.vertices,
        faces=scene.mesh.faces,
        name=scene.mesh.name,
        points=scene.points.cpu(),
        normals=scene.normals.cpu(),
        free=scene.free.cpu(),
        visible=pack(scene.visible.cpu()),
        n=scene.visible.shape[-1],
        seed=scene.seed,
        passable=scene.passable.cpu(),
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save(data, f)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _load(path: Path, device) -> Scene:
    from deepcov.sim3d.world import unpack

    d = torch.load(path, weights_only=False)  # written by _store on this machine
    move = {k: d[k].to(device) for k in ("points", "normals", "free", "passable")}
    return Scene(
        Mesh(d["vertices"], d["faces"], d["name"]),
        move["points"],
        move["normals"],
        move["free"],
        unpack(d["visible"], d["n"]).to(device),
        d["seed"],
        move["passable"],
    )
