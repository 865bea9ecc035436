"""The meadow's scenery: the ground, the grass texture and tufts, rocks and trees."""

from __future__ import annotations

import math

import numpy as np
import trimesh

from .common import PLANT, TAG_RIGID, double_sided, lathe, sway_tag, vertex_colored


def _periodic_noise(n: int, rng: np.random.Generator, lo: float, hi: float) -> np.ndarray:
    """(n, n) tileable noise in [0, 1] of spatial frequencies lo..hi (cycles per tile), by filtering white noise in
    Fourier space (periodic by construction), equalised to a uniform histogram."""
    k = np.fft.fftfreq(n) * n
    kk = np.hypot(*np.meshgrid(k, k, indexing="ij"))
    band = np.exp(-0.5 * ((np.log(np.maximum(kk, 1e-3)) - np.log(np.sqrt(lo * hi))) / (0.5 * np.log(hi / lo) + 0.3)) ** 2)
    band[0, 0] = 0.0
    f = np.real(np.fft.ifft2(np.fft.fft2(rng.standard_normal((n, n))) * band))
    return (np.argsort(np.argsort(f.ravel())).reshape(n, n) + 0.5) / f.size


def ground_mesh(size_x: float, size_y: float, color, seed: int = 0) -> trimesh.Trimesh:
    """A ground plane z = 0 of ``size_x`` x ``size_y`` [cm] with a little colour variation (for exporters with
    ``[render] terrain`` off: the renderer draws the ground to the horizon with :func:`grass_texture`)."""
    n = 40
    xs = np.linspace(-size_x / 2, size_x / 2, n)
    ys = np.linspace(-size_y / 2, size_y / 2, n)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    verts = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a, b = (i * n + j).ravel(), ((i + 1) * n + j).ravel()
    c, d = b + 1, a + 1
    faces = np.column_stack([a, b, c, a, c, d]).reshape(-1, 3)
    return trimesh.Trimesh(verts, faces, vertex_colors=ground_colors(len(verts), color, seed), process=False)


def ground_colors(n: int, color, seed: int) -> np.ndarray:
    """(n, 4) uint8 vertex colours of an exported ground: ``color`` with a little variation from ``seed``."""
    rng = np.random.default_rng(seed)
    col = np.clip(np.array(color)[None, :] * rng.uniform(0.85, 1.12, (n, 1)), 0, 1)
    return np.column_stack([(col * 255).astype(np.uint8), np.full(n, 255, np.uint8)])


def grass_texture(seed: int, n: int = 256) -> np.ndarray:
    """The ground's texture (n, n, 4) uint8, tileable: three noise fields the ground shader mixes at two scales:
    R fine blades and their shadows, G clumps, B patches (lush or dry); A unused (255)."""
    rng = np.random.default_rng(seed + 17)
    blades = _periodic_noise(n, rng, 40.0, 110.0)
    clumps = _periodic_noise(n, rng, 8.0, 24.0)
    patches = _periodic_noise(n, rng, 1.5, 4.0)
    img = np.stack([blades, clumps, patches, np.ones((n, n))], axis=-1)
    return (img * 255).round().astype(np.uint8)


def cloud_texture(seed: int, n: int = 256) -> np.ndarray:
    """The sky's clouds (n, n, 4) uint8, tileable: R billows, G their detail, B where the sky is clear or
    overcast (the shader mixes them into a cover); A unused (255)."""
    rng = np.random.default_rng(seed + 23)
    billows = _periodic_noise(n, rng, 3.0, 9.0)
    detail = _periodic_noise(n, rng, 14.0, 40.0)
    regions = _periodic_noise(n, rng, 1.0, 2.5)
    img = np.stack([billows, detail, regions, np.ones((n, n))], axis=-1)
    return (img * 255).round().astype(np.uint8)


def tuft_mesh(seed: int = 0) -> trimesh.Trimesh:
    """A tuft of grass: six curved blades 7-15 cm high from one foot, both sides, swaying (darker at the foot)."""
    rng = np.random.default_rng(seed)
    verts, faces, cols = [], [], []
    for _ in range(6):
        a = rng.uniform(0, 2 * np.pi)
        h = rng.uniform(7.0, 15.0)
        lean = rng.uniform(0.15, 0.5)
        w = rng.uniform(0.4, 0.7)
        d = np.array([math.cos(a), math.sin(a), 0.0])
        side = np.array([-d[1], d[0], 0.0])
        foot = d * rng.uniform(0.0, 1.2)
        base = len(verts)
        for k, t in enumerate((0.0, 0.55)):
            c = foot + d * lean * h * t * t + np.array([0, 0, h * t])
            half = 0.5 * w * (1.0 - t)
            verts += [c - side * half, c + side * half]
            g = 0.55 + 0.45 * t
            cols += [[0.22 * g, 0.42 * g, 0.12 * g]] * 2
        verts.append(foot + d * lean * h + np.array([0, 0, h]))  # the tip
        cols.append([0.24, 0.45, 0.13])
        faces += [[base, base + 2, base + 3], [base, base + 3, base + 1], [base + 2, base + 4, base + 3]]
    m = double_sided(np.array(verts), np.array(faces), np.array(cols))
    m.visual.vertex_colors[:, 3] = PLANT
    return m


def _noise3(p: np.ndarray, seed: int) -> np.ndarray:
    """Smooth lattice noise in [-1, 1] at points (n, 3) (trilinear between hashed lattice values)."""
    rng = np.random.default_rng(seed)
    table = rng.uniform(-1, 1, 4096)
    perm = rng.permutation(4096)
    i = np.floor(p).astype(np.int64)
    f = p - i
    f = f * f * (3 - 2 * f)
    out = 0.0
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                h = perm[(perm[(perm[(i[:, 0] + dx) % 4096] + i[:, 1] + dy) % 4096] + i[:, 2] + dz) % 4096]
                w = (f[:, 0] if dx else 1 - f[:, 0]) * (f[:, 1] if dy else 1 - f[:, 1]) * (f[:, 2] if dz else 1 - f[:, 2])
                out = out + w * table[h]
    return out


def rock_mesh(radius: float, seed: int = 0) -> trimesh.Trimesh:
    """A boulder around a collision sphere of ``radius`` centred at the origin: a lumpy, faceted ball within about
    -10 / +6 % of the sphere, grey-brown with speckles and moss on its top."""
    m = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    d = m.vertices
    bump = 0.07 * _noise3(d * 1.6 + 3.1, seed) + 0.035 * _noise3(d * 4.3, seed + 1)
    m.vertices = d * (radius * (0.97 + bump))[:, None]
    n = trimesh.Trimesh(m.vertices, m.faces, process=False).vertex_normals
    speck = 0.5 + 0.5 * _noise3(d * 9.0, seed + 2)
    base = np.array([0.50, 0.47, 0.42]) * (0.75 + 0.4 * speck[:, None])
    moss = np.clip((n[:, 2] - 0.55) * 3.0, 0, 1) * np.clip(0.5 + _noise3(d * 3.0, seed + 3), 0, 1)
    rgb = base * (1 - moss[:, None]) + np.array([0.28, 0.40, 0.15]) * moss[:, None]
    return vertex_colored(m, rgb)


def tree_mesh(radius: float, height: float, seed: int = 0, canopy: bool = True) -> trimesh.Trimesh:
    """A tree over a trunk obstacle (a cylinder of ``radius`` and ``height`` from the origin up): the bark-coloured
    trunk, flared at the foot and tapering, three branches, and a canopy of lumpy foliage clusters around its upper
    part, from about 0.4 of its height up (rigid trunk; the foliage sways a little)."""
    rng = np.random.default_rng(seed)
    rings = 12
    z = np.linspace(0.0, height, rings)
    r = radius * (1.0 + 0.45 * np.exp(-z / (0.6 * radius)) - 0.3 * z / height)
    trunk = lathe(np.column_stack([z, r]), 18)
    trunk.apply_transform(trimesh.transformations.rotation_matrix(-math.pi / 2, [0, 1, 0]))  # x axis -> z axis
    v = trunk.vertices
    bark = 0.5 + 0.5 * _noise3(np.column_stack([v[:, 0] * 0.4, v[:, 1] * 0.4, v[:, 2] * 0.03]), seed)
    rgb = np.array([0.33, 0.24, 0.16]) * (0.7 + 0.5 * bark[:, None])
    parts = [(trunk, rgb, TAG_RIGID)]
    if canopy:  # a crown from 0.4 of the trunk's height up (seen from flower height, not only from above)
        crown = max(4.5 * radius, 60.0)
        mid = np.array([0.0, 0.0, 0.75 * height])
        for k in range(3):  # branches into the crown
            a = 2 * math.pi * k / 3 + rng.uniform(-0.4, 0.4)
            br = trimesh.creation.cylinder(radius=0.28 * radius, height=0.9 * crown, sections=8)
            br.apply_translation([0, 0, 0.45 * crown])
            br.apply_transform(trimesh.transformations.rotation_matrix(math.radians(50), [-math.sin(a), math.cos(a), 0]))
            br.apply_translation([0.0, 0.0, 0.5 * height])
            parts.append((br, np.tile([0.30, 0.22, 0.15], (len(br.vertices), 1)), TAG_RIGID))
        centres = [mid + [0, 0, 0.55 * crown]]
        for k in range(7):  # a ring around the trunk's top ...
            a = 2 * math.pi * k / 7 + rng.uniform(-0.3, 0.3)
            centres.append(mid + [0.7 * crown * math.cos(a), 0.7 * crown * math.sin(a), rng.uniform(-0.2, 0.35) * crown])
        for k in range(4):  # ... and a lower one
            a = 2 * math.pi * (k + 0.5) / 4 + rng.uniform(-0.3, 0.3)
            centres.append(mid + [0.5 * crown * math.cos(a), 0.5 * crown * math.sin(a), -0.5 * crown])
        for j, c in enumerate(centres):
            blob = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
            d = blob.vertices
            s = crown * rng.uniform(0.45, 0.62) * (1.0 + 0.22 * _noise3(d * 2.2 + j, seed + 10 + j))
            blob = trimesh.Trimesh(d * s[:, None] + c, blob.faces, process=False)
            leaf = 0.5 + 0.5 * _noise3(blob.vertices * 0.09, seed + 30 + j)
            under = np.clip(0.75 + 0.3 * d[:, 2], 0.55, 1.0)[:, None]  # darker underneath and inside
            rgb = np.array([0.20, 0.38, 0.12]) * (0.65 + 0.6 * leaf[:, None]) * under
            parts.append((blob, rgb, sway_tag(0.12)))
    return trimesh.util.concatenate([vertex_colored(m, rgb, tag) for m, rgb, tag in parts])
