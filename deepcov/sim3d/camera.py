"""The lattice and the pan-tilt-zoom camera (world3d.md §4-§6): cell centres, orientations, and what a
pose sees before occlusion.

A pose is (cell, orientation); orientation o = (pan * n_tilts + tilt) * n_zooms + zoom. Pan p points the
camera (360 / pan_steps) * p degrees counter-clockwise from +x about z; tilt t raises it tilts_deg[t]
degrees above the horizontal; zoom z gives a square field of view fovs_deg[z] reaching ranges_m[z].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from deepcov.sim3d.config import MOVES, World3DConfig


def cell_centres(config: World3DConfig, dtype=torch.float32, device=None) -> torch.Tensor:
    """[C, 3] centres of the lattice cells, cell index i + nx * (j + ny * k)."""
    nx, ny, nz = config.lattice
    k, j, i = torch.meshgrid(torch.arange(nz), torch.arange(ny), torch.arange(nx), indexing="ij")
    ijk = torch.stack([i, j, k], dim=-1).reshape(-1, 3).to(dtype)
    lo = torch.tensor([-config.half_width, -config.half_width, 0.0], dtype=dtype)
    return (lo + (ijk + 0.5) * config.cell).to(device)


def neighbours(config: World3DConfig, device=None) -> torch.Tensor:
    """[C, 7] the cell each move leads to, -1 where it would leave the lattice (world3d.md §4)."""
    nx, ny, nz = config.lattice
    k, j, i = torch.meshgrid(torch.arange(nz), torch.arange(ny), torch.arange(nx), indexing="ij")
    ijk = torch.stack([i, j, k], dim=-1).reshape(-1, 1, 3)
    moved = ijk + torch.tensor(MOVES)
    size = torch.tensor([nx, ny, nz])
    inside = ((moved >= 0) & (moved < size)).all(-1)
    index = moved[..., 0] + nx * (moved[..., 1] + ny * moved[..., 2])
    return torch.where(inside, index, -1).to(device)


@dataclass(frozen=True)
class Orientations:
    """Every camera orientation's frame and reach: each field is [O, ...] (O = config.n_orientations)."""

    forward: torch.Tensor  # [O, 3] unit view direction
    right: torch.Tensor  # [O, 3]
    up: torch.Tensor  # [O, 3]
    tan_half: torch.Tensor  # [O] tan(fov / 2)
    reach: torch.Tensor  # [O] range, metres

    @staticmethod
    def of(config: World3DConfig, dtype=torch.float32, device=None) -> Orientations:
        return orientation_frames(
            config, [360.0 * p / config.pan_steps for p in range(config.pan_steps)], config.tilts_deg, dtype, device
        )


def orientation_frames(config: World3DConfig, pans_deg, tilts_deg, dtype=torch.float32, device=None) -> Orientations:
    """The frames of every (pan, tilt, zoom) in pans_deg x tilts_deg x the config's zooms, in that order."""
    pan, tilt, zoom = torch.meshgrid(
        torch.tensor(list(pans_deg), dtype=torch.float64),
        torch.tensor(list(tilts_deg), dtype=torch.float64),
        torch.arange(config.n_zooms, dtype=torch.float64),
        indexing="ij",
    )
    return pose_frames(config, pan.reshape(-1), tilt.reshape(-1), zoom.reshape(-1).long(), dtype, device)


def pose_frames(config: World3DConfig, pan_deg, tilt_deg, zoom, dtype=torch.float32, device=None) -> Orientations:
    """The frames of any poses: pan and tilt in degrees (float [O]) and zoom levels (long [O]), one frame each
    (world3d.md §5); computed in float64, then cast. The lattice's orientations are ``orientation_frames``'."""
    psi = torch.deg2rad(pan_deg.to(torch.float64))
    tau = torch.deg2rad(tilt_deg.to(torch.float64))
    zoom = zoom.to(device=psi.device, dtype=torch.long)
    tan_half = torch.deg2rad(torch.tensor(config.fovs_deg, dtype=torch.float64, device=psi.device)).div(2).tan()[zoom]
    reach = torch.tensor(config.ranges_m, dtype=torch.float64, device=psi.device)[zoom]
    forward = torch.stack([tau.cos() * psi.cos(), tau.cos() * psi.sin(), tau.sin()], dim=-1)
    right = torch.stack([psi.sin(), -psi.cos(), torch.zeros_like(psi)], dim=-1)
    up = torch.linalg.cross(right, forward, dim=-1)
    return Orientations(*(x.to(dtype=dtype, device=device) for x in (forward, right, up, tan_half, reach)))


def in_view(
    cameras: torch.Tensor,
    frames: Orientations,
    points: torch.Tensor,
    normals: torch.Tensor,
    max_incidence_deg: float,
    paired: bool = False,
) -> torch.Tensor:
    """Inside the frustum and range and facing the camera (world3d.md §6), before occlusion.

    cameras [C, 3], points and normals [N, 3] -> bool [C, O, N], every camera in every orientation; with
    ``paired`` (O = C) camera c in orientation c only -> bool [C, N]. The frustum is closed; a point on a
    camera's own position is never in view.
    """
    d = points[None] - cameras[:, None]  # [C, N, 3] camera -> point
    dist = d.norm(dim=-1)
    facing = -(d * normals[None]).sum(-1) >= math.cos(math.radians(max_incidence_deg)) * dist
    spec, per_frame = ("cnk,ck->cn", (slice(None), None)) if paired else ("cnk,ok->con", (None, slice(None), None))
    per_camera = (Ellipsis,) if paired else (slice(None), None)
    depth = torch.einsum(spec, d, frames.forward)
    side = torch.einsum(spec, d, frames.right).abs()
    rise = torch.einsum(spec, d, frames.up).abs()
    limit = depth * frames.tan_half[per_frame]
    return (
        (depth > 0)
        & (side <= limit)
        & (rise <= limit)
        & (dist[per_camera] <= frames.reach[per_frame])
        & (facing & (dist > 0))[per_camera]
    )
