"""The flowers as drawn: each head's frame (the one place a head's position and axis come from: the heads, the
stems' tips and the perches of perched butterflies all take it), stems, leaves, and the perches.

A head sits where the flowers' layout has it (x, y, the stem's height: the simulation's flower, where butterflies
land); its frame is its placement without its spin about its axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh
import warp as wp

from ..assets import butterflies, flowers
from ..kernels import perch as kperch
from ..kernels.grid import ColumnGridBuilder

LEAN_MAX = 0.15  # a stem's head is at most this far off its foot per cm of height (about 8.5 degrees) [1]
BOW_MAX = 0.05  # a stem bows towards its lean at most this share of its height at its middle [1] ...
BOWS_CM = (0.0, 1.2, 2.4, 3.6)  # ... as one of these bows [cm] (a mesh each: the largest not over its own)
STEM_RINGS = 6  # a bowed stem's segments
LEAVES = (2, 3)  # leaves per stem (at random, either) ...
LEAF_AT = (0.1, 0.6)  # ... between these shares of its height
PERCH_GAP = 0.02  # a perched butterfly's body stands this share of its wing length clear of the head [1]
PERCH_COLUMN_CM = 20.0  # the perches' grid columns are at least this wide [cm]


def rot_z(angles: np.ndarray) -> np.ndarray:
    """(n, 4, 4) rotations about z by ``angles`` [rad]."""
    c, s = np.cos(angles), np.sin(angles)
    m = np.tile(np.eye(4), (len(angles), 1, 1))
    m[:, 0, 0], m[:, 0, 1], m[:, 1, 0], m[:, 1, 1] = c, -s, s, c
    return m


@dataclass(frozen=True)
class Stems:
    """Each flower's stem (n of each): from its foot on the ground it rises ``height`` [cm] to the head, leaning
    ``lean`` (x, y: the head's offset from the foot per unit of height) and bowed ``bow`` [cm] at its middle
    towards its lean (4 t (1 - t) of it at height t of 1), drawn with stem mesh ``variant`` (of BOWS_CM)."""

    foot: np.ndarray  # (n, 2) [cm]
    height: np.ndarray  # (n,) [cm]
    lean: np.ndarray  # (n, 2) [1]
    bow: np.ndarray  # (n,) [cm]
    variant: np.ndarray  # (n,) int

    def point(self, t) -> np.ndarray:
        """The stem's axis at height ``t`` of its height (a number or one per stem) [cm], (n, 3)."""
        t = np.broadcast_to(np.asarray(t, float), self.height.shape)
        side = self.bow * 4.0 * t * (1.0 - t)
        xy = self.foot + self.lean * (self.height * t)[:, None] + self.direction * side[:, None]
        return np.column_stack([xy, self.height * t])

    def tip_axis(self) -> np.ndarray:
        """The axis' direction at the head (unit), (n, 3)."""
        d = np.column_stack([self.lean - self.direction * (4.0 * self.bow / self.height)[:, None], np.ones(len(self.height))])
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    @property
    def direction(self) -> np.ndarray:
        """The lean's direction in the ground plane (unit; +x where it does not lean), (n, 2)."""
        size = np.linalg.norm(self.lean, axis=1, keepdims=True)
        return np.where(size > 0, self.lean / np.maximum(size, 1e-12), [1.0, 0.0])

    def poses(self) -> np.ndarray:
        """The stem meshes' instance transforms (n, 4, 4): the unit stem turned towards its lean, scaled to its
        height, sheared by its lean, on its foot (its top on the head)."""
        d = self.direction
        m = np.tile(np.eye(4), (len(self.height), 1, 1))
        m[:, 0, 0], m[:, 0, 1], m[:, 1, 0], m[:, 1, 1] = d[:, 0], -d[:, 1], d[:, 1], d[:, 0]
        m[:, :2, 2] = self.lean * self.height[:, None]
        m[:, 2, 2] = self.height
        m[:, :2, 3] = self.foot
        return m


def stems(fl: dict, seed: int, vary: bool = True) -> Stems:
    """The flowers' stems, their heads where the layout has them (x, y, height); ``vary``: each leaning up to
    LEAN_MAX in a direction of its own and bowed up to BOW_MAX of its height (``seed``'s draw), else straight."""
    n = len(fl["height"])
    h = np.asarray(fl["height"], float).reshape(-1)
    lean, bow, variant = np.zeros((n, 2)), np.zeros(n), np.zeros(n, int)
    if vary:
        rng = np.random.default_rng(seed + 2)
        size, a = rng.uniform(0.0, LEAN_MAX, n), rng.uniform(0.0, 2 * math.pi, n)
        lean = np.column_stack([size * np.cos(a), size * np.sin(a)])
        want = rng.uniform(0.0, BOW_MAX, n) * h
        variant = np.searchsorted(BOWS_CM, want, side="right") - 1  # the largest bow not over the flower's own
        bow = np.asarray(BOWS_CM)[variant]
    foot = np.asarray(fl["xy"], float).reshape(-1, 2) - lean * h[:, None]
    return Stems(foot, h, lean, bow, variant)


def head_frames(fl: dict, seed: int, vary: bool = True) -> np.ndarray:
    """Each flower's head frame (n, 4, 4): its origin the head's centre on its stem's tip (where the layout has
    the head), z along the stem's axis there."""
    st = stems(fl, seed, vary)
    z = st.tip_axis()
    x = np.cross([0.0, 1.0, 0.0], z)  # (z is never horizontal: a stem leans less than 45 degrees)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    frames = np.tile(np.eye(4), (len(z), 1, 1))
    frames[:, :3, 0], frames[:, :3, 1], frames[:, :3, 2] = x, np.cross(z, x), z
    frames[:, :3, 3] = st.point(1.0)
    return frames


def leaf_poses(st: Stems, spin: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """LEAVES leaves per stem on its axis between LEAF_AT of its height, turned to alternate sides, sized at
    random: their instance transforms (m, 4, 4)."""
    n = len(st.height)
    count = rng.integers(LEAVES[0], LEAVES[1] + 1, n)
    k = np.concatenate([np.arange(c) for c in count])
    of = np.repeat(np.arange(n), count)
    t = np.sort(rng.uniform(*LEAF_AT, (n, LEAVES[1])), axis=1)[of, k]
    m = rot_z(spin[of] + math.pi * k + rng.uniform(-0.5, 0.5, len(k)))
    m[:, :3, :3] *= rng.uniform(0.75, 1.2, len(k))[:, None, None]
    m[:, :3, 3] = stem_points(st, of, t)
    return m


def stem_points(st: Stems, of: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Points on the axes of stems ``of`` at heights ``t`` of theirs [cm], (m, 3)."""
    sub = Stems(st.foot[of], st.height[of], st.lean[of], st.bow[of], st.variant[of])
    return sub.point(t)


def flower_parts(fl: dict, seed: int, vary: bool = False) -> list[tuple[np.ndarray, trimesh.Trimesh, trimesh.Trimesh | None, float]]:
    """The flowers (:func:`warpfly.scene.layout_flowers`) as static meshes and their placements: per part (stems,
    leaves, one head mesh per kind and colour) the (n, 4, 4) instance transforms, the near mesh, the far mesh (or
    None: near level only) and the size whose projection picks the level [cm]; ``seed`` spins them about their
    stems (and with ``vary``, leans and bows the stems, :func:`stems`, and puts 2-3 leaves on each; else straight
    stems, two leaves each)."""
    n = len(fl["height"])
    if n == 0:
        return []
    out = []
    rng = np.random.default_rng(seed + 1)  # each flower's spin about its stem
    spin = rng.uniform(0, 2 * math.pi, n)
    st = stems(fl, seed, vary)
    poses = st.poses()
    for v in np.unique(st.variant):  # one stem mesh per bow
        bow, rings = BOWS_CM[v], (1 if BOWS_CM[v] == 0.0 else STEM_RINGS)
        out.append((poses[st.variant == v], flowers.stem_mesh(6, bow, rings), flowers.stem_mesh(3, bow, max(rings // 3, 1)), 8.0))
    if vary:
        leaves = leaf_poses(st, spin, np.random.default_rng(seed + 3))
    else:
        leaves = []
        for k, a in enumerate((spin, spin + math.pi)):
            rot = rot_z(a)
            rot[:, 0, 3], rot[:, 1, 3] = fl["xy"][:, 0], fl["xy"][:, 1]
            rot[:, 2, 3] = fl["height"] * (0.25 + 0.2 * k)
            leaves.append(rot)
        leaves = np.concatenate(leaves)
    out.append((leaves, flowers.leaf_mesh(), None, 8.0))  # leaves: near level only
    # heads: one instanced mesh per (kind, colour) and level
    frames = head_frames(fl, seed, vary)
    keys = np.column_stack([fl["kind"], np.round(fl["color"], 3)])
    uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
    for u, key in enumerate(uniq):
        sel = np.flatnonzero(inverse.ravel() == u)
        kind = flowers.FLOWER_KINDS[int(key[0])]
        color = tuple(key[1:4])
        out.append((frames[sel] @ rot_z(spin[sel]), flowers.flower_mesh(kind, color), flowers.flower_far_mesh(kind, color),
                    2.0 * flowers.FLOWER_GEOMETRY[kind].head_radius))
    return out


def perch_frames(fl: dict, seed: int, vary: bool = True) -> np.ndarray:
    """Each flower's perch (n, 4, 4): its head frame moved up its axis to the head's highest point (its kind's
    :func:`warpfly.assets.flowers.head_top`)."""
    frames = head_frames(fl, seed, vary)
    top = np.array([flowers.head_top(flowers.FLOWER_KINDS[int(k)]) for k in fl["kind"]]).reshape(-1)
    frames[:, :3, 3] += frames[:, :3, 2] * top[:, None]
    return frames


def perches(fl: dict, seed: int, device, vary: bool = True) -> kperch.Perches:
    """The flowers as the pose kernels find a perched butterfly's (kernels/perch.py), on ``device``."""
    pr = kperch.Perches()
    n = len(fl["height"])
    pr.count = n
    if n == 0:
        return pr
    at = np.column_stack([fl["xy"], fl["height"]]).astype(np.float32)
    pr.at = wp.array(at, dtype=wp.vec3, device=device)
    pr.frame = wp.array(perch_frames(fl, seed, vary).astype(np.float32), dtype=wp.mat44, device=device)
    reach = 2.0 * float(np.abs(at[:, :2]).max()) + 2.0
    builder = ColumnGridBuilder((reach, reach), n, PERCH_COLUMN_CM, device)
    builder.build(pr.at)
    pr.grid = builder.grid
    return pr


def perch_closed(sp) -> float:
    """A perched butterfly's folded wings' flapping angle [rad]: its species' highest upstroke (warpfly.behaviour's
    folded wings), from which the drawn wings open as the simulation's do."""
    return math.radians(sp.flap_max_up_deg)


def perch_lift(sp, name: str) -> float:
    """How far above what it stands on a perched butterfly's centre is [cm]: its body's lowest point at any level
    of detail, and a gap."""
    low = min(float(butterflies.body_mesh(sp, name, lvl).vertices[:, 2].min()) for lvl in butterflies.LEVELS)
    return -low + PERCH_GAP * sp.wing_length_cm


# Grass (issue 30): TUFT_TIERS tiers, each as dense as the scene's tufts; the ones after the first are short grass,
# SHORT of the scene's tufts' size (their pixels are most of their cost); tier k is drawn from TUFT_PX x TIER_STEP^k
# on screen (of a tuft of the scene's height): 1 / TIER_STEP^k as far as the scene's, so the grass thins ...
TUFT_TIERS, TIER_STEP, SHORT = 3, 1.8, 0.5
# ... each tuft's colour times v (1 + 0.6 q, 1 + 0.15 q, 1 - 0.35 q): value v in VALUE, dryness q in [0, 1]
VALUE, DRY = (0.8, 1.2), np.array([0.6, 0.15, -0.35])


def tuft_tiers(count: int, ax: float, ay: float, seed: int, vary: bool) -> list[tuple[np.ndarray, float]]:
    """The grass tufts over the area ``ax`` x ``ay`` [cm] around the origin: (poses (n, 4, 4), the screen height
    [px] from which they are drawn) per tier, turned and scaled at random. Tier 0 holds ``count`` tufts (as
    without ``vary``); with ``vary`` TUFT_TIERS - 1 more tiers as dense of short grass, each reaching 1 / TIER_STEP
    as far as the one before, and every tuft's colour factor minus 1 in its matrix's bottom row (shaders/mesh.vert)."""
    from .instances import TUFT_PX

    out = []
    for k in range(TUFT_TIERS if vary else 1):
        rng = np.random.default_rng(seed + 5 + 1000 * k)
        poses = rot_z(rng.uniform(0, 2 * math.pi, count))
        scale = rng.uniform(0.7, 1.3, count) * (SHORT if k else 1.0)
        poses[:, :3, :3] *= scale[:, None, None]
        poses[:, 0, 3], poses[:, 1, 3] = rng.uniform(-ax / 2, ax / 2, count), rng.uniform(-ay / 2, ay / 2, count)
        if vary:
            tint = np.random.default_rng(seed + 7 + 1000 * k)
            v, q = tint.uniform(*VALUE, count), tint.uniform(0, 1, count) ** 2
            poses[:, 3, :3] = v[:, None] * (1.0 + q[:, None] * DRY) - 1.0
        out.append((poses, TUFT_PX * TIER_STEP ** k))
    return out


def tuft_tints(poses: np.ndarray) -> np.ndarray:
    """Each tuft's colour factor (n, 3) (1: the tuft mesh's own colours)."""
    return 1.0 + poses[:, 3, :3]
