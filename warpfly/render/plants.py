"""The flowers as drawn: each head's frame (the one place a head's position and axis come from: the heads, the
stems' tips and the perches of perched butterflies all take it), stems, leaves, and the perches.

A head sits where the flowers' layout has it (x, y, the stem's height: the simulation's flower, where butterflies
land); its frame is its placement without its spin about its axis.
"""

from __future__ import annotations

import math

import numpy as np
import trimesh
import warp as wp

from ..assets import butterflies, flowers
from ..kernels import perch as kperch
from ..kernels.grid import ColumnGridBuilder

PERCH_GAP = 0.02  # a perched butterfly's body stands this share of its wing length clear of the head [1]
PERCH_COLUMN_CM = 20.0  # the perches' grid columns are at least this wide [cm]


def rot_z(angles: np.ndarray) -> np.ndarray:
    """(n, 4, 4) rotations about z by ``angles`` [rad]."""
    c, s = np.cos(angles), np.sin(angles)
    m = np.tile(np.eye(4), (len(angles), 1, 1))
    m[:, 0, 0], m[:, 0, 1], m[:, 1, 0], m[:, 1, 1] = c, -s, s, c
    return m


def head_frames(fl: dict, seed: int) -> np.ndarray:
    """Each flower's head frame (n, 4, 4): its origin the head's centre, z along its axis."""
    n = len(fl["height"])
    frames = np.tile(np.eye(4), (n, 1, 1))
    frames[:, 0, 3], frames[:, 1, 3], frames[:, 2, 3] = fl["xy"][:, 0], fl["xy"][:, 1], fl["height"]
    return frames


def flower_parts(fl: dict, seed: int) -> list[tuple[np.ndarray, trimesh.Trimesh, trimesh.Trimesh | None, float]]:
    """The flowers (:func:`warpfly.scene.layout_flowers`) as static meshes and their placements: per part (stems,
    leaves, one head mesh per kind and colour) the (n, 4, 4) instance transforms, the near mesh, the far mesh (or
    None: near level only) and the size whose projection picks the level [cm]; ``seed`` spins them about their
    stems."""
    n = len(fl["height"])
    if n == 0:
        return []
    out = []
    rng = np.random.default_rng(seed + 1)  # each flower's spin about its stem
    spin = rng.uniform(0, 2 * math.pi, n)
    frames = head_frames(fl, seed)
    stems = np.tile(np.eye(4), (n, 1, 1))
    stems[:, 0, 3], stems[:, 1, 3] = fl["xy"][:, 0], fl["xy"][:, 1]
    stems[:, 2, 2] = fl["height"]
    out.append((stems, flowers.stem_mesh(), flowers.stem_mesh(3), 8.0))
    leaves = []
    for k, a in enumerate((spin, spin + math.pi)):
        rot = rot_z(a)
        rot[:, 0, 3], rot[:, 1, 3] = fl["xy"][:, 0], fl["xy"][:, 1]
        rot[:, 2, 3] = fl["height"] * (0.25 + 0.2 * k)
        leaves.append(rot)
    out.append((np.concatenate(leaves), flowers.leaf_mesh(), None, 8.0))  # leaves: near level only
    # heads: one instanced mesh per (kind, colour) and level
    keys = np.column_stack([fl["kind"], np.round(fl["color"], 3)])
    uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
    for u, key in enumerate(uniq):
        sel = np.flatnonzero(inverse.ravel() == u)
        kind = flowers.FLOWER_KINDS[int(key[0])]
        poses = frames[sel] @ rot_z(spin[sel])
        color = tuple(key[1:4])
        out.append((poses, flowers.flower_mesh(kind, color), flowers.flower_far_mesh(kind, color),
                    2.0 * flowers.FLOWER_GEOMETRY[kind].head_radius))
    return out


def perch_frames(fl: dict, seed: int) -> np.ndarray:
    """Each flower's perch (n, 4, 4): its head frame moved up its axis to the head's highest point (its kind's
    :func:`warpfly.assets.flowers.head_top`)."""
    frames = head_frames(fl, seed)
    top = np.array([flowers.head_top(flowers.FLOWER_KINDS[int(k)]) for k in fl["kind"]]).reshape(-1)
    frames[:, :3, 3] += frames[:, :3, 2] * top[:, None]
    return frames


def perches(fl: dict, seed: int, device) -> kperch.Perches:
    """The flowers as the pose kernels find a perched butterfly's (kernels/perch.py), on ``device``."""
    pr = kperch.Perches()
    n = len(fl["height"])
    pr.count = n
    if n == 0:
        return pr
    at = np.column_stack([fl["xy"], fl["height"]]).astype(np.float32)
    pr.at = wp.array(at, dtype=wp.vec3, device=device)
    pr.frame = wp.array(perch_frames(fl, seed).astype(np.float32), dtype=wp.mat44, device=device)
    reach = 2.0 * float(np.abs(at[:, :2]).max()) + 2.0
    builder = ColumnGridBuilder((reach, reach), n, PERCH_COLUMN_CM, device)
    builder.build(pr.at)
    pr.grid = builder.grid
    return pr


def perch_lift(sp, name: str) -> float:
    """How far above what it stands on a perched butterfly's centre is [cm]: its body's lowest point at any level
    of detail, and a gap."""
    low = min(float(butterflies.body_mesh(sp, name, lvl).vertices[:, 2].min()) for lvl in butterflies.LEVELS)
    return -low + PERCH_GAP * sp.wing_length_cm
