"""The flower kinds, their default colours and geometry: what a scene file may name and what the flowers'
layout needs, without the meshes (:mod:`.flowers`, which re-exports them, builds those with trimesh)."""

from __future__ import annotations

from dataclasses import dataclass

FLOWER_KINDS = ("daisy", "tulip", "cosmos", "sunflower")
DEFAULT_COLORS = {
    "daisy": (0.97, 0.97, 0.95),
    "tulip": (0.90, 0.15, 0.20),
    "cosmos": (0.95, 0.45, 0.75),
    "sunflower": (1.00, 0.80, 0.10),
}


@dataclass(frozen=True)
class FlowerGeometry:
    """Head radius [cm] per kind, for landing (the head sits at the stem's top, z = height)."""

    head_radius: float
    petals: int


FLOWER_GEOMETRY = {
    "daisy": FlowerGeometry(3.0, 14),
    "tulip": FlowerGeometry(2.5, 6),
    "cosmos": FlowerGeometry(4.0, 8),
    "sunflower": FlowerGeometry(7.0, 20),
}
