"""Batches, families and levels of detail: the butterflies and flowers as the GL meshes they are drawn with.

A *batch* is one GL mesh drawn with a varying number of instances: one per (species, part, level) and per
(flower part, kind, colour, level), never one node per butterfly. A *family* is the instances that share one
placement and pick a level per frame: the butterflies of one species (levels high / low / far, parts body /
left wing / right wing) or one static flower mesh (levels near / far). The far level is drawn one of three
ways (``far``): instanced like the near levels, merged (one non-instanced mesh of ``capacity`` copies of a
template whose vertices the pose kernel writes), or splatted by kernels/splat.py (no GL mesh at all).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pyrender
import trimesh
import warp as wp

from ..assets import butterflies, flowers, scenery
from ..kernels import poses as kp
from . import gl
from .look import KIND_LIT, KIND_WING, material
from .plants import flower_parts, perch_closed, perch_lift, perches, rot_z, stems, tuft_tiers  # noqa: F401 (flower_parts: warpfly.export's)

# Level of detail: projected size [px] at which a butterfly's wing length moves to the high / low mesh (below
# px_low: the far mesh, one quad per wing), and at which a flower's head diameter keeps its full mesh.
BUTTERFLY_PX = {"auto": (40.0, 6.0), "high": (0.0, 0.0), "low": (math.inf, 0.0)}
FLOWER_PX = 6.0
TUFT_PX = 5.0  # a tuft of grass is drawn from this height on screen [px] (below: not at all)
TUFT_HEIGHT_CM = 12.0
MAX_TUFTS = 400_000
LEVEL_NAMES = ("high", "low", "far")
FAR_MODES = {"instanced": kp.FAR_INSTANCED, "merged": kp.FAR_MERGED, "splat": kp.FAR_SPLAT}
USED_LEVELS = {"auto": (True, True, True), "high": (True, False, False), "low": (False, True, False)}
# instances a species' high and low levels hold at most, where a lower level takes the rest (detail "auto"): more
# than a 1080p frame shows at 40 px (high) and 6 px (low), so the host's share of the render stays bounded
NEAR_CAPACITY = (16384, 262144)
UNBOUNDED = 2**31 - 1
TAG_BUTTERFLY_MAX = 0.25  # vertex tags below this are butterfly parts (shaders/common.glsl) ...
MAX_COPIES = 63  # ... so a tag holds at most this many sub-frame poses (in 255ths)
TAG_THIN = 0.375  # tags from 0.25 to 0.5: rigid vertices of a surface lit through (the merged far level's wings)


def resolve_far(far: str, on_cuda: bool) -> str:
    """The far level's way of drawing for a ``[render] far`` value: "auto" is "splat" on CUDA (where GL's few
    graphics units spend most of a large frame on sub-pixel triangles), "instanced" on the CPU."""
    if far == "auto":
        far = "splat" if on_cuda else "instanced"
    if far not in FAR_MODES:
        raise ValueError(f"far: expected one of {', '.join(FAR_MODES)} or 'auto', got {far!r}")
    return far


def beat_shape(sp) -> kp.Beat:
    """A species' wing-beat shape (kernels/kinematics.py) as the pose kernels take it (radians)."""
    from ..sim.model import pack_species

    p = pack_species(sp)  # (the flight kernel's own values: one conversion, warpfly.sim.model.SPECIES_PARAMS)
    b = kp.Beat()
    b.downstroke = p.downstroke_fraction
    b.cycloid = p.flap_cycloid
    b.feather_lead = p.feather_lead
    b.feather_sharpness = p.feather_sharpness
    b.feather_up = p.feather_up
    b.feather_down = p.feather_down
    b.pitch_dynamic = p.pitch_dynamic
    b.pitch_lag = p.pitch_lag
    b.pitch_up = p.pitch_up
    b.pitch_down = p.pitch_down
    return b


def soup(tm: trimesh.Trimesh, part=None):
    """A mesh as triangle soup, as pyrender lays out an unsmoothed mesh: position, face normal (the vertex normal
    where ``tm.metadata["smooth"]``: petals), colour (RGBA in [0, 1]) per vertex, and the part (0 body, 1 left wing,
    2 right wing; 0 for one-part meshes) per vertex."""
    t_pos = tm.vertices[tm.faces].reshape(-1, 3).astype(np.float32)
    if tm.metadata.get("smooth"):
        t_nrm = np.asarray(tm.vertex_normals)[tm.faces].reshape(-1, 3).astype(np.float32)
    else:
        t_nrm = np.repeat(tm.face_normals, 3, axis=0).astype(np.float32)
    t_col = (np.asarray(tm.visual.vertex_colors)[tm.faces].reshape(-1, 4) / 255.0).astype(np.float32)
    t_part = np.repeat(np.zeros(len(tm.faces), np.int32) if part is None else np.asarray(part, np.int32), 3)
    return t_pos, t_nrm, t_col, t_part


def lit_mesh(tm, kind: int = KIND_LIT, poses: np.ndarray | None = None, copies: int = 0) -> pyrender.Mesh:
    """A pyrender mesh of flat-shaded triangles (as :func:`soup` lays them out) for the shaders' surface ``kind``:
    a vertex-coloured trimesh (the colours' alpha: the shaders' tag), or an
    :class:`warpfly.assets.butterflies.TexturedMesh` with its texture; instanced by ``poses`` (n, 4, 4) if given;
    ``copies`` > 0: its butterfly vertices' tag says that many sub-frame poses per instance (shaders/common.glsl)."""
    textured = isinstance(tm, butterflies.TexturedMesh)
    mesh = tm.mesh if textured else tm
    t_pos, t_nrm, t_col, _ = soup(mesh)
    if copies > 0:
        if copies > MAX_COPIES:
            raise ValueError(f"blur poses: at most {MAX_COPIES} per butterfly (a vertex tag), got {copies}")
        t_col[t_col[:, 3] < TAG_BUTTERFLY_MAX, 3] = copies / 255.0
    uv = tm.uv[mesh.faces].reshape(-1, 2).astype(np.float32) if textured else None
    prim = pyrender.Primitive(positions=t_pos, normals=t_nrm, texcoord_0=uv, color_0=t_col, poses=poses,
                              material=material(kind, linear_texture(tm.image) if textured else None))
    return pyrender.Mesh([prim])


def linear_texture(image: np.ndarray) -> np.ndarray:
    """An (H, W, 4) uint8 texture with its colours' linear values (``c ** 2.2``; alpha as it is): GL's mipmaps
    average the texels as they are, and an average of encoded colours is darker than the light it stands for
    (a wing's yellow and black a third of their light, small on screen)."""
    out = image.copy()
    out[:, :, :3] = np.round(255.0 * (image[:, :, :3] / 255.0) ** 2.2).astype(np.uint8)
    return out


def wing_roots(swarm) -> np.ndarray:
    """Each butterfly's left wing root in its body frame [cm], (N, 3) float32 (the right one: y mirrored)."""
    length = np.array([sp.wing_length_cm for sp in swarm.species], dtype=np.float64)[swarm.species_id_np]
    return (length[:, None] * np.array([0.05, 0.06, 0.05])).astype(np.float32)


@dataclass
class Batch:
    """One mesh drawn with a varying number of instances. Instanced: pyrender draws ``len(primitive.poses)``
    instances, so ``full[:count]`` (a view of the capacity-sized array the GL buffer was made from) sets the
    count. Merged (far level): one non-instanced mesh of ``capacity`` copies of a template of ``nv`` vertices
    whose positions and normals the kernel writes; ``positions[:count * nv]`` sets the count."""

    mesh: pyrender.Mesh
    capacity: int
    full: np.ndarray  # the primitive's capacity-sized pose (instanced) or position (merged) array
    nv: int = 0  # merged: template vertices per instance (0: instanced)
    copies: int = 1  # instanced: rows per instance (a butterfly's sub-frame poses)
    template: object = None  # merged: kernels.poses.Template
    node: pyrender.Node = None
    count: int = 0
    counter: int = 0  # its level's entry of the instance counters
    # the upload's arrays (warpfly.render.poses): host staging, what the kernel writes, the CUDA registration
    host: wp.array = None  # (rows, width) on the CPU
    dev: wp.array = None  # the host one on the CPU, a device copy on CUDA
    registered: wp.RegisteredGLBuffer = None

    splat = False

    @property
    def merged(self) -> bool:
        return self.nv > 0

    @property
    def buffer_id(self) -> int:
        """The GL buffer the kernel's rows go to (merged: the vertex buffer; instanced: the instance buffer)."""
        return gl.buffer_id(self.mesh.primitives[0], self.merged)

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, floats per row) of that buffer: vertices x (position, normal, RGBA), or instances x 4x4."""
        return (self.capacity * self.nv, 10) if self.merged else (self.capacity * self.copies, 16)

    def rows(self, count: int) -> int:
        return count * self.nv if self.merged else count * self.copies

    def set_count(self, count: int) -> None:
        self.count = count
        self.mesh.is_visible = count > 0  # pyrender skips it: no per-primitive Python and GL state work for nothing
        prim = self.mesh.primitives[0]
        if self.merged:
            gl.set_vertices(prim, self.full[:count * self.nv])
        else:
            gl.set_instances(prim, self.full[:count * self.copies])


@dataclass
class Splat:
    """A far level drawn by kernels/splat.py: ``far`` holds the far instances' indices (written by the pose
    kernels) and the far template (triangle soup) the splat kernel rasterises."""

    far: kp.Far
    count: int = 0
    counter: int = 0  # its level's entry of the instance counters

    splat = True
    merged = False
    capacity = UNBOUNDED  # never capped: its ids array holds every member

    def set_count(self, count: int) -> None:
        self.count = count


@dataclass
class Family:
    """Instances that share one placement and pick a level per frame (see the module's docstring)."""

    levels: list  # per level: list of Batch (parts) or [Splat], or None where the level is not drawn
    args: kp.Family  # the family as the pose kernels take it (members or poses, radius, size, thresholds)
    butterflies: bool
    n: int  # instances

    @property
    def count_at(self) -> int:
        """First entry of this family's instance counters (one per level)."""
        return self.args.count_at


class Instances:
    """Builds and holds every batch and family of a world, added to a pyrender scene.

    Args:
        scene: the pyrender scene the meshes are added to.
        world: the :class:`warpfly.world.World` (its swarm's species and its flowers).
        far: how the far level is drawn: "instanced", "merged" or "splat".
        detail: "auto" (level of detail by projected size), "high" or "low" (every butterfly at that level).
        flower_seed: seed of the flowers' random spin about their stems (and of the grass tufts).
        copies: sub-frame poses per butterfly's body at the near levels (motion blur; 1: none) ...
        wing_copies: ... and of its wings at the low and the high level (0: ``copies``).
        tufts: (count, area x, area y [cm]) of the grass tufts, spread uniformly over that area around the origin.
        plants_vary: the stems lean and bow, each its own way, with 2-3 leaves (warpfly.render.plants.stems).
        grass_vary: denser grass near the camera, thinning with distance, each tuft's colour its own.
    """

    near_capacity = NEAR_CAPACITY  # (high, low): see NEAR_CAPACITY

    def __init__(self, scene: pyrender.Scene, world, far: str, detail: str, flower_seed: int, copies: int = 1,
                 tufts: tuple[int, float, float] = (0, 0.0, 0.0), wing_copies: tuple[int, int] = (0, 0),
                 plants_vary: bool = True, grass_vary: bool = False):
        self.scene, self.world, self.far, self.detail = scene, world, far, detail
        self.copies = copies
        self.wing_copies = tuple(n or copies for n in wing_copies)  # (low, high)
        self.device = world.device
        self.families: list[Family] = []
        self.batches: list[Batch] = []  # every GL mesh, in the order built
        self.butterfly_batches: list[Batch] = []
        self.far_batches: list[Batch] = []  # GL meshes of the far levels (they cast no shadow)
        self.flower_nodes: list[pyrender.Node] = []
        self.tuft_batches: list[Batch] = []
        self.n_counts = 0  # instance counters of all families together
        self.stem_feet = stems(world.flowers, flower_seed, plants_vary).foot  # (n, 2) [cm]
        self.tufts = np.zeros((0, 3))  # (x, y, scale) of each grass tuft [cm, 1]
        self._build_flowers(world.flowers, flower_seed, plants_vary)
        self.perches = perches(world.flowers, flower_seed, self.device, plants_vary)  # where perched butterflies stand
        self._build_tufts(*tufts, seed=flower_seed, vary=grass_vary)
        self._build_butterflies(world.swarm)
        # the families whose far level kernels/splat.py draws (none with detail high / low)
        self.splat_families = [(f, f.levels[-1][0]) for f in self.families if f.levels[-1] and f.levels[-1][0].splat]

    # ------------------------------------------------------------------ levels
    def _instanced(self, tm, capacity: int, copies: int = 1, wing: bool = False) -> Batch:
        """An instanced mesh of ``capacity`` instances of ``copies`` rows each: a vertex-coloured trimesh, or an
        :class:`warpfly.assets.butterflies.TexturedMesh` (a wing: the shaders' wing surface, as is ``wing``)."""
        full = np.zeros((capacity * copies, 4, 4), dtype=np.float32)
        kind = KIND_WING if wing or isinstance(tm, butterflies.TexturedMesh) else KIND_LIT
        mesh = lit_mesh(tm, kind, poses=full, copies=copies)
        return self._add(Batch(mesh, capacity, full=mesh.primitives[0].poses, copies=copies))

    def _template(self, t_pos, t_nrm, t_col, t_part) -> kp.Template:
        """A triangle soup (:func:`soup`) on the device, as the kernels take it."""
        t = kp.Template()
        t.pos = wp.array(t_pos, dtype=wp.vec3, device=self.device)
        t.nrm = wp.array(t_nrm, dtype=wp.vec3, device=self.device)
        t.col = wp.array(t_col[:, :3], dtype=wp.vec3, device=self.device)
        t.part = wp.array(t_part, dtype=int, device=self.device)
        return t

    def _merged(self, tm: trimesh.Trimesh, capacity: int, part=None) -> Batch:
        """``capacity`` copies of ``tm`` as one non-instanced mesh (triangle soup, as pyrender lays out an unsmoothed
        mesh: position, normal, colour per vertex); ``part`` per face picks the matrix (butterflies: 0 body, 1 left
        wing, 2 right wing)."""
        t_pos, t_nrm, t_col, t_part = soup(tm, part)
        t_col[t_part > 0, 3] = TAG_THIN  # a butterfly's wings: lit through like the instanced wings
        nv = len(t_pos)
        positions = np.zeros((capacity * nv, 3), np.float32)  # nothing drawn until the kernel writes them
        prim = pyrender.Primitive(positions=positions, normals=np.tile(t_nrm, (capacity, 1)),
                                  color_0=np.tile(t_col, (capacity, 1)), material=material(KIND_LIT))
        return self._add(Batch(pyrender.Mesh([prim]), capacity, full=prim.positions, nv=nv,
                               template=self._template(t_pos, t_nrm, t_col, t_part)))

    def _far_level(self, tm: trimesh.Trimesh, capacity: int, part=None):
        """The far level of a family as this renderer draws it (see ``far``)."""
        if self.far == "instanced":
            return self._instanced(tm, capacity)
        if self.far == "merged":
            return self._merged(tm, capacity, part)
        far = kp.Far()
        far.mode = kp.FAR_SPLAT
        far.ids = wp.zeros(capacity, dtype=int, device=self.device)
        far.mesh = self._template(*soup(tm, part))
        return Splat(far)

    def _add(self, b: Batch) -> Batch:
        b.node = self.scene.add(b.mesh)
        self.batches.append(b)
        return b

    def _family(self, levels: list, n: int, butterflies: bool, members=None, poses=None, *, radius: float,
                size: float, px: tuple[float, float], caps: tuple[int, int] = (UNBOUNDED, UNBOUNDED)) -> Family:
        args = kp.Family()
        args.cap_high, args.cap_low = caps
        if members is not None:
            args.members = wp.array(members, dtype=int, device=self.device)
        if poses is not None:
            args.poses = wp.array(poses.astype(np.float32), dtype=wp.mat44, device=self.device)
        args.radius, args.size = radius, size
        args.px_high, args.px_low = px
        args.count_at = self.n_counts
        fam = Family(levels, args, butterflies, n)
        for k, lv in enumerate(levels):
            for b in lv or ():
                b.counter = self.n_counts + k
        self.n_counts += len(levels)
        self.families.append(fam)
        return fam

    # ------------------------------------------------------------------ flowers and butterflies
    def _static(self, poses: np.ndarray, near: trimesh.Trimesh, far: trimesh.Trimesh | None, size: float,
                px: float = FLOWER_PX) -> Batch:
        """A static part (fixed (n, 4, 4) transforms) with its near mesh and optional far mesh; returns the near
        batch."""
        n = len(poses)
        radius = float(np.linalg.norm(near.vertices, axis=1).max())
        nb = self._instanced(near, n)
        fb = None if far is None else self._far_level(far, n)
        if fb is not None and not fb.splat:
            self.far_batches.append(fb)
        self._family([[nb], [fb] if fb else None], n, False, poses=poses, radius=radius, size=size,
                     px=(math.inf, px))
        return nb

    def _build_tufts(self, count: int, ax: float, ay: float, seed: int, vary: bool = False) -> None:
        """Grass tufts scattered over the area (:func:`warpfly.render.plants.tuft_tiers`); drawn near only."""
        count = min(int(count), MAX_TUFTS)
        if count <= 0:
            return
        mesh, feet = scenery.tuft_mesh(seed), []
        for poses, px in tuft_tiers(count, ax, ay, seed, vary):
            feet.append(np.column_stack([poses[:, 0, 3], poses[:, 1, 3], np.linalg.norm(poses[:, :3, 0], axis=1)]))
            self.tuft_batches.append(self._static(poses, mesh, None, size=TUFT_HEIGHT_CM, px=px))
        self.tufts = np.vstack(feet)

    def _build_flowers(self, fl: dict, seed: int, vary: bool) -> None:
        for poses, near, far, size in flower_parts(fl, seed, vary):
            self.flower_nodes.append(self._static(poses, near, far, size=size).node)
        self.flower_nodes += [b.node for b in self.far_batches]

    def _build_butterflies(self, sw) -> None:
        sid = sw.species_id_np
        self.root = wp.array(wing_roots(sw), dtype=wp.vec3, device=self.device)  # each butterfly's left wing root [cm]
        names = self.world.species_names
        for k, sp in enumerate(sw.species):
            members = np.flatnonzero(sid == k).astype(np.int32)
            if not len(members):
                continue
            levels = []
            used = USED_LEVELS[self.detail]
            # a level is capped only where a lower one takes the butterflies it has no room for
            caps = tuple(min(len(members), cap) if used[j + 1] else UNBOUNDED for j, cap in enumerate(self.near_capacity))
            for j, (lvl, on) in enumerate(zip(butterflies.LEVELS, used)):
                if not on:
                    levels.append(None)
                    continue
                room = caps[j] if j < 2 and caps[j] < UNBOUNDED else len(members)
                parts = [m for _, m in butterflies.butterfly_parts(sp, names[k], lvl)]
                if lvl == "far" and self.far != "instanced":  # one template: body and wings, faces tagged by part
                    tag = np.concatenate([np.full(len(tm.faces), j) for j, tm in enumerate(parts)])
                    levels.append([self._far_level(trimesh.util.concatenate(parts), len(members), part=tag)])
                else:
                    wing = {"low": self.wing_copies[0], "high": self.wing_copies[1]}.get(lvl, 1)
                    body = 1 if lvl == "far" else self.copies
                    levels.append([self._instanced(tm, room, n, wing=j > 0)
                                   for j, (tm, n) in enumerate(zip(parts, (body, wing, wing)))])
                    if lvl == "far":
                        self.far_batches += levels[-1]
                self.butterfly_batches += [b for b in levels[-1] if not b.splat]
            fam = self._family(levels, len(members), True, members=members, radius=1.6 * sp.wing_length_cm,
                               size=sp.wing_length_cm, px=BUTTERFLY_PX[self.detail], caps=caps)
            fam.args.beat = beat_shape(sp)
            fam.args.perch_lift = perch_lift(sp, names[k])
            fam.args.perch_closed = perch_closed(sp)

    # ------------------------------------------------------------------ what was drawn
    def drawn(self, n_butterflies: int) -> dict:
        """Instances drawn in the last frame: butterflies per level (and culled), flower parts near / far."""
        out = {"butterflies": dict.fromkeys(LEVEL_NAMES, 0), "flower_parts": {"near": 0, "far": 0}}
        for f in self.families:
            for k, lv in enumerate(f.levels):
                if not lv:
                    continue
                if f.butterflies:
                    out["butterflies"][LEVEL_NAMES[k]] += lv[0].count
                else:
                    out["flower_parts"][("near", "far")[k]] += lv[0].count
        out["butterflies"]["culled"] = n_butterflies - sum(out["butterflies"].values())
        return out
