"""The look of a frame: the sun, the sky, the light around, the haze, the grass and the wind, as the shaders
(``shaders/mesh.frag``) and the splat kernel (kernels/splat.py) both use them.

Colours in the scene are sRGB-like values in [0, 1]; lighting happens on their linear values (``c ** 2.2``) and
the result is encoded back with a soft shoulder instead of clipping: ``(1 - exp(-EXPOSURE c)) ** (1 / 2.2)``
(:func:`encode`; the sky's colours are given as they are to appear: :func:`unencode`). A surface of albedo ``a`` and normal ``n`` is lit by

    a * (E(n) + t E(-n)),   E(n) = mix(ground_light, sky_light, (1 + n.z) / 2) + sun * max(n . l, 0) * visible

(``visible``: 1 in the sun, 0 in a shadow, soft in between; ``t``: the share of the light on its other side a
thin wing lets through, ``wing_translucency``, 0 for every other surface), then hazed towards the sky's colour in the
direction it is seen: ``mix(c, sky(d), 1 - exp(-distance / haze_distance))``, complete at the far plane (so the
ground meets the sky without an edge). The sky is a gradient from the horizon's colour to the zenith's with a
glow around the sun, and clouds (a layer high above: two lookups of a tileable noise texture, drifting with the
wind, faded towards the horizon).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

GLOW_STRENGTH, GLOW_POWER = 0.30, 28.0  # the sun's glow in the sky: strength and falloff (a power of cos)
SUN_DISC, SUN_RADIUS_DEG = 4.0, 0.7  # the sun's disc: brightness, angular radius
BOUNCE = 0.45  # light from the ground: this share of the sky light, tinted by the grass
# which surface a material is (shaders/mesh.frag reads it from the metallic factor, in tenths)
KIND_LIT, KIND_GROUND, KIND_SKY, KIND_WING = 0, 1, 2, 3
GRASS_TILES_CM = (55.0, 0.0, 1400.0)  # the grass texture's tiles: fine (blades), unused, coarse (patches) [cm]
BLADE_CONTRAST = 0.55


EXPOSURE = 1.25
# a wing lets this share of the light on its other side through (butterfly wings are a few scale layers thick:
# seen from below against the sky they glow in their colours instead of showing a dark underside)
WING_TRANSLUCENCY = 0.45
# clouds: the share of the sky they cover, their layer's scale (texture tiles per unit of d.xy / d.z) and how fast
# they drift with the wind (tiles per second)
CLOUD_COVER, CLOUD_SCALE, CLOUD_DRIFT = 0.35, 0.22, 0.004


def linear(rgb) -> np.ndarray:
    """sRGB-like colour in [0, 1] -> linear (the gamma 2.2 the shaders use)."""
    return np.asarray(rgb, dtype=np.float64) ** 2.2


def encode(c) -> np.ndarray:
    """Linear light -> the frame's colour in [0, 1] (as the shaders encode it)."""
    return (1.0 - np.exp(-EXPOSURE * np.maximum(np.asarray(c, dtype=np.float64), 0.0))) ** (1 / 2.2)


def unencode(rgb) -> np.ndarray:
    """The linear light that :func:`encode` shows as ``rgb``."""
    return -np.log(1.0 - np.minimum(linear(rgb), 0.995)) / EXPOSURE


def direction(elevation_deg: float, azimuth_deg: float) -> np.ndarray:
    """Unit vector towards a point at that elevation above the horizon and azimuth from +x towards +y."""
    e, a = math.radians(elevation_deg), math.radians(azimuth_deg)
    return np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])


@dataclass(frozen=True)
class Look:
    """The scene's [world] look fields (warpfly.scene.World), resolved."""

    sun_dir: tuple[float, float, float]  # towards the sun (unit)
    sun_color: tuple[float, float, float]
    sun_intensity: float
    sky_zenith: tuple[float, float, float]
    sky_horizon: tuple[float, float, float]
    sky_light: float
    ground_lush: tuple[float, float, float]
    ground_dry: tuple[float, float, float]
    haze_distance_cm: float
    wind_direction: tuple[float, float]  # unit, in the ground plane
    wind_sway_cm: float  # lean per metre of height [cm]
    wind_gust_hz: float
    grass_tufts_per_m2: float
    tree_canopies: bool
    wing_translucency: float = WING_TRANSLUCENCY  # (not a scene field: 0 shows wings opaque)
    clouds: float = CLOUD_COVER  # the share of the sky clouds cover (not a scene field: 0, a clear sky)

    @classmethod
    def from_world(cls, w) -> Look:
        """From a :class:`warpfly.scene.World`."""
        wd = math.radians(w.wind_direction_deg)
        return cls(sun_dir=tuple(direction(w.sun_elevation_deg, w.sun_azimuth_deg)), sun_color=tuple(w.sun_color),
                   sun_intensity=w.sun_intensity, sky_zenith=tuple(w.sky_color), sky_horizon=tuple(w.sky_horizon_color),
                   sky_light=w.sky_light, ground_lush=tuple(w.ground_color), ground_dry=tuple(w.ground_dry_color),
                   haze_distance_cm=w.haze_distance_cm, wind_direction=(math.cos(wd), math.sin(wd)),
                   wind_sway_cm=w.wind_sway_cm, wind_gust_hz=w.wind_gust_hz, grass_tufts_per_m2=w.grass_tufts_per_m2,
                   tree_canopies=w.tree_canopies)

    @property
    def sky_light_rgb(self) -> np.ndarray:
        """Light from the sky above on a surface facing up (linear RGB)."""
        return self.sky_light * linear(0.5 * (np.asarray(self.sky_zenith) + np.asarray(self.sky_horizon)))

    @property
    def ground_light_rgb(self) -> np.ndarray:
        """Light from the ground below on a surface facing down (linear RGB)."""
        return BOUNCE * self.sky_light * np.sqrt(linear(self.ground_lush) * linear(self.sky_horizon))

    def uniforms(self, haze_end_cm: float) -> dict:
        """The shaders' uniforms of this look (``haze_end_cm``: where the haze is complete: the sky dome) [cm]."""
        return {
            "u_sun_dir": self.sun_dir,
            "u_sky_zenith": tuple(unencode(self.sky_zenith)),
            "u_sky_horizon": tuple(unencode(self.sky_horizon)),
            "u_sky_light": tuple(self.sky_light_rgb),
            "u_ground_light": tuple(self.ground_light_rgb),
            "u_glow": (GLOW_STRENGTH, GLOW_POWER, SUN_DISC, math.cos(math.radians(SUN_RADIUS_DEG))),
            "u_haze": (1.0 / self.haze_distance_cm, haze_end_cm, 0.0, 0.0),
            "u_ground_lush": tuple(linear(self.ground_lush)),
            "u_ground_dry": tuple(linear(self.ground_dry)),
            "u_wind": (*self.wind_direction, self.wind_sway_cm, self.wind_gust_hz),
            "u_ground": (1.0 / GRASS_TILES_CM[0], 0.0, 1.0 / GRASS_TILES_CM[2], BLADE_CONTRAST),
            "u_exposure": EXPOSURE,
            "u_translucency": self.wing_translucency,
            "u_clouds": (self.clouds, CLOUD_SCALE, CLOUD_DRIFT, 0.0),
        }


def material(kind: int, image: np.ndarray | None = None):
    """A pyrender material for the shaders' surface ``kind`` (KIND_*), with a texture (H, W, 4) uint8 if given."""
    import pyrender

    tex = None if image is None else pyrender.Texture(source=image, source_channels="RGBA")
    return pyrender.MetallicRoughnessMaterial(metallicFactor=kind / 10.0, roughnessFactor=1.0, baseColorTexture=tex)
