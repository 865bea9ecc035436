"""Ambient occlusion baked into the ground (issue 30): the ground around what stands on it (flower stems, grass
tufts, rocks, tree trunks) sees less of the sky, and its contact with them is darker.

Made once per renderer on the host: each thing standing on the ground is a footprint (a disc of radius ``r``
around x, y) that hides ``strength`` of the light around it, falling off as ``exp(-(d - r) / falloff)`` with the
distance ``d`` from its centre (all of it inside); footprints together let through the product of what each
lets through. The result is a single-channel texture over the ground the footprints cover (clamped at its edge,
where nothing is left to occlude), which the ground shader samples by world position (``u_ao``, one mipmapped
lookup) and multiplies into the light from the sky and the ground, and by half as much into the sun's
(``[render]``-like switch: ``RenderSettings.ambient_occlusion``).
"""

from __future__ import annotations

import math

import numpy as np

TEXELS = 2048  # the texture's size (texels along its longer side) at most ...
TEXEL_CM = 0.35  # ... and its texels at least this wide [cm]
STEM = (0.55, 2.0)  # a stem: strength at its surface, falloff [cm]
TUFT = (0.45, 1.2, 2.5)  # a grass tuft (at its scale 1): strength, radius of its foot, falloff [cm]
SOLID = (0.6, 0.3)  # a rock or a trunk: strength at its foot, falloff in units of its radius
SMALL = 24  # footprints reaching at most this many texels are baked together
REACH = 4.0  # a footprint's texels reach this many falloffs past its radius
MARGIN_CM = 20.0  # the texture's edge: this far outside every footprint's reach [cm]


def footprints(stem_feet: np.ndarray, tufts: np.ndarray, obstacles) -> np.ndarray:
    """The footprints (k, 5: x, y, radius, strength, falloff [cm]) of stems at ``stem_feet`` (n, 2) [cm], tufts
    ``tufts`` (m, 3: x, y, scale) and the obstacles (spheres: the rock's rim on the ground; cylinders: the trunk
    and its flared foot)."""
    rows = [np.column_stack([stem_feet, np.full((len(stem_feet), 3), [0.35, *STEM])])]
    if len(tufts):
        s = tufts[:, 2]
        rows.append(np.column_stack([tufts[:, :2], TUFT[1] * s, np.full(len(s), TUFT[0]), TUFT[2] * s]))
    for ob in obstacles:
        c = ob.center_cm
        if ob.shape == "sphere":
            if abs(c[2]) >= ob.radius_cm:
                continue  # off the ground
            r = math.sqrt(ob.radius_cm**2 - c[2] ** 2)
        else:
            r = 1.45 * ob.radius_cm  # (assets.scenery.tree_mesh: the trunk's foot flares to this)
        rows.append(np.array([[c[0], c[1], r, SOLID[0], SOLID[1] * r]]))
    return np.vstack(rows) if rows else np.zeros((0, 5))


def bake(prints: np.ndarray) -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """The ground's occlusion texture (h, w) uint8 (255: open sky) over the footprints, and where it lies: (x0,
    y0, 1 / width, 1 / height) [cm, 1/cm] (texture coordinates (p - origin) / size, row 0 at y0)."""
    reach = prints[:, 2] + REACH * prints[:, 4]
    lo = (prints[:, :2] - reach[:, None]).min(axis=0) - MARGIN_CM
    hi = (prints[:, :2] + reach[:, None]).max(axis=0) + MARGIN_CM
    size = hi - lo
    texel = max(TEXEL_CM, float(size.max()) / TEXELS)
    w, h = (4 * int(math.ceil(v / texel / 4)) for v in size)  # (rows of whole words: GL's unpack alignment)
    size = np.array([w, h]) * texel
    lit = np.zeros((h, w), np.float32)  # log of the light let through
    k = np.ceil(reach / texel).astype(int)
    for j in np.flatnonzero(k > SMALL):  # large footprints (rocks, trunks): their window at once
        (x0, y0), (x1, y1) = _texels(prints[j, :2] - reach[j], lo, texel, w, h), _texels(prints[j, :2] + reach[j], lo, texel, w, h)
        gx, gy = np.meshgrid(lo[0] + (np.arange(x0, x1) + 0.5) * texel, lo[1] + (np.arange(y0, y1) + 0.5) * texel)
        lit[y0:y1, x0:x1] += _let_through(prints[j], np.hypot(gx - prints[j, 0], gy - prints[j, 1]))
    small = np.flatnonzero(k <= SMALL)  # many small ones (stems, tufts): texel offsets at once for all of them
    if small.size:
        kk = int(k[small].max())
        c = (prints[small, :2] - lo) / texel
        i = np.floor(c).astype(int)
        for dy in range(-kk, kk + 1):
            for dx in range(-kk, kk + 1):
                x, y = i[:, 0] + dx, i[:, 1] + dy
                d = np.hypot(x + 0.5 - c[:, 0], y + 0.5 - c[:, 1]) * texel
                keep = (x >= 0) & (x < w) & (y >= 0) & (y < h) & (d < reach[small])
                np.add.at(lit, (y[keep], x[keep]), _let_through(prints[small[keep]].T, d[keep]))
    return np.round(255.0 * np.exp(lit)).astype(np.uint8), (float(lo[0]), float(lo[1]), 1.0 / size[0], 1.0 / size[1])


def _let_through(p: np.ndarray, d: np.ndarray) -> np.ndarray:
    """log of the light a footprint (x, y, radius, strength, falloff; or those as rows) lets through at distance d
    from its centre (0 beyond its reach)."""
    occ = p[3] * np.exp(-np.maximum(d - p[2], 0.0) / p[4])
    return np.where(d < p[2] + REACH * p[4], np.log1p(-occ), 0.0).astype(np.float32)


def _texels(p: np.ndarray, lo: np.ndarray, texel: float, w: int, h: int) -> tuple[int, int]:
    x, y = np.floor((p - lo) / texel).astype(int)
    return int(np.clip(x, 0, w)), int(np.clip(y, 0, h))


def ground_texture(image: np.ndarray):
    """The occlusion texture as the ground's material takes it (pyrender flips rows on upload: row 0 of
    ``image``, at y0, becomes texture coordinate 0), clamped at its edge."""
    import pyrender
    from pyrender.constants import GLTF

    sampler = pyrender.Sampler(wrapS=GLTF.CLAMP_TO_EDGE, wrapT=GLTF.CLAMP_TO_EDGE)
    return pyrender.Texture(source=np.ascontiguousarray(image[::-1]), source_channels="R", sampler=sampler)
