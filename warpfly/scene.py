"""Scene files (TOML): world, flowers, population, behaviour, camera, render settings and custom species.

Everything is validated before any work starts; errors name the file, the field path and the bad value
(unknown key, wrong type, out of range, a flower outside the world, an unknown species, ...). Shipped scenes
live in ``scenes/`` (installed as ``warpfly.scenes``); ``warpfly render`` with no argument uses
``meadow.toml``. A user can copy a shipped scene and change it.

The schema (the pydantic models) is in :mod:`warpfly.scene_schema`; this module reads, checks and lays out.
"""

from __future__ import annotations

import math
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from .assets.flower_kinds import DEFAULT_COLORS, FLOWER_GEOMETRY, FLOWER_KINDS
from .errors import ConfigError
from .flower_layout import spaced
from .scene_schema import (CAMERA_REACH, DEFAULT_COEFFICIENTS, NUMBER_MAX, WORLD_MAX_CM, Behaviour, Camera, Flower,
                           FlowerField, Obstacle, Population, Render, Scene, World)
from .species import PRESETS, Species, did_you_mean, format_validation_error, short_value

# the scene's models are re-exported (warpfly.scene.World, ... as the docstrings name them)
__all__ = ["CAMERA_REACH", "DEFAULT_COEFFICIENTS", "NUMBER_MAX", "WORLD_MAX_CM", "Behaviour", "Camera", "Flower",
           "FlowerField", "LoadedScene", "Obstacle", "Population", "Render", "Scene", "World", "flower_area", "load_scene",
           "parse_scene", "read_scene_text", "scale_mix", "scale_population", "shipped_scenes"]

DEFAULT_SCENE = "meadow"


class LoadedScene:
    """A validated scene with its species resolved and its flowers laid out (deterministic in the seeds)."""

    def __init__(self, scene: Scene, custom: dict[str, Species], where: str):
        self.scene = scene
        self.where = where
        self.custom = custom
        self.species_names = [k for k, v in scene.population.mix.items() if v > 0]
        self.species = [custom.get(k) or PRESETS[k] for k in self.species_names]
        self.flowers = layout_flowers(scene, where)

    @property
    def half_extent(self) -> np.ndarray:
        s = self.scene.world.size_cm
        return np.array([s[0] / 2, s[1] / 2, s[2]])


def flower_area(scene: Scene) -> tuple[float, float]:
    """The area the procedural flower field covers (x, y) [cm]: ``flowers.area_cm``, else 0.9 of the world's."""
    sx, sy, _ = scene.world.size_cm
    ax, ay = scene.flowers.area_cm or [0.9 * sx, 0.9 * sy]
    return float(ax), float(ay)


def layout_flowers(scene: Scene, where: str) -> dict[str, np.ndarray]:
    """Flower positions (x, y), heights, kinds (index into FLOWER_KINDS), colours, capacities, head radii; the
    procedural field spaced so that no two heads come closer than warpfly.flower_layout.GAP_CM."""
    f = scene.flowers
    sx, sy, _ = scene.world.size_cm
    ax, ay = flower_area(scene)
    rng = np.random.default_rng(f.seed)
    n = f.count
    xy = np.column_stack([rng.uniform(-ax / 2, ax / 2, n), rng.uniform(-ay / 2, ay / 2, n)])
    kinds = rng.choice([FLOWER_KINDS.index(k) for k in f.kinds], n) if n else np.zeros(0, int)
    if f.colors:
        colors = np.asarray(f.colors)[rng.integers(0, len(f.colors), n)] if n else np.zeros((0, 3))
    else:
        colors = np.array([DEFAULT_COLORS[FLOWER_KINDS[k]] for k in kinds]).reshape(-1, 3)
    heights = rng.uniform(*f.height_cm, n)
    caps = np.full(n, f.capacity)
    if f.explicit:
        e = f.explicit
        for i, fl in enumerate(e):
            x, y = fl.position_cm
            if abs(x) > sx / 2 or abs(y) > sy / 2:
                raise ConfigError(f"{where}: flowers.explicit.{i}.position_cm = {fl.position_cm}: outside the world "
                                  f"(x within +-{sx / 2}, y within +-{sy / 2})")
        xy = np.vstack([xy, [fl.position_cm for fl in e]])
        kinds = np.concatenate([kinds, [FLOWER_KINDS.index(fl.kind) for fl in e]]).astype(int)
        colors = np.vstack([colors, [fl.color or DEFAULT_COLORS[fl.kind] for fl in e]])
        heights = np.concatenate([heights, [fl.height_cm for fl in e]])
        caps = np.concatenate([caps, [fl.capacity for fl in e]])
    if abs(ax) > sx or abs(ay) > sy:
        raise ConfigError(f"{where}: flowers.area_cm = {[ax, ay]}: larger than the world {[sx, sy]}")
    if len(heights) and heights.max() >= scene.world.size_cm[2]:
        raise ConfigError(f"{where}: flowers.height_cm: flowers of {heights.max():.0f} cm do not fit under the "
                          f"world's height {scene.world.size_cm[2]}")
    radii = np.array([FLOWER_GEOMETRY[FLOWER_KINDS[k]].head_radius for k in kinds]).reshape(-1)
    xy = spaced(xy.reshape(-1, 2), radii, n, (ax / 2, ay / 2), rng)
    return {"xy": xy.reshape(-1, 2), "height": heights, "kind": kinds.astype(int), "color": colors.reshape(-1, 3),
            "capacity": caps.astype(int), "head_radius": radii.reshape(-1)}


def scale_mix(mix: dict[str, int], n: int) -> dict[str, int]:
    """A species mix rescaled to n butterflies in the same proportions, by largest remainder (exactly n, none
    negative; with fewer butterflies than species, the smallest shares get none)."""
    total = sum(mix.values())
    exact = {k: v * n / total for k, v in mix.items()}
    scaled = {k: math.floor(x) for k, x in exact.items()}
    by_remainder = sorted(mix, key=lambda k: (-(exact[k] - scaled[k]), list(mix).index(k)))
    for k in by_remainder[:n - sum(scaled.values())]:
        scaled[k] += 1
    return scaled


def scale_population(scene: Scene, n: int, keep_density: bool = True) -> dict:
    """Overrides that give ``scene`` n butterflies in the same species proportions. With ``keep_density`` the
    world's ground, the population's start area and the procedural flower field grow (or shrink) with the
    population, so butterflies and flowers per square metre stay as the scene has them (otherwise 1e5 butterflies
    in a meadow made for 300 are so dense that every neighbour query returns thousands); heights, explicit
    flowers, obstacles and the camera stay as they are. The ground only grows (fewer butterflies than the scene
    has keep its world, so its explicit flowers and obstacles stay inside)."""
    over: dict = {"population": {"mix": scale_mix(scene.population.mix, n)}}
    if not keep_density:
        return over
    k = math.sqrt(max(n / sum(scene.population.mix.values()), 1.0))  # linear scale of the ground
    sx, sy, sz = scene.world.size_cm
    over["world"] = {"size_cm": [sx * k, sy * k, sz]}
    area = scene.population.area_cm or [0.8 * sx, 0.8 * sy]
    over["population"]["area_cm"] = [area[0] * k, area[1] * k]
    fl = scene.flowers
    if fl.count:
        farea = flower_area(scene)
        over["flowers"] = {"count": int(min(max(round(fl.count * k * k), 1), 1_000_000)),
                           "area_cm": [farea[0] * k, farea[1] * k]}
    return over


def check_numbers(data, where: str, path: str = "") -> None:
    """Every number of a scene's raw data (custom species and coefficient tables included) is finite and at most
    NUMBER_MAX in size; the error names the field by its dotted path."""
    if isinstance(data, dict):
        for k, v in data.items():
            check_numbers(v, where, f"{path}.{k}" if path else str(k))
    elif isinstance(data, list):
        for k, v in enumerate(data):
            check_numbers(v, where, f"{path}.{k}")
    elif isinstance(data, float) and not math.isfinite(data):
        raise ConfigError(f"{where}: {path} = {data}: not a finite number")
    elif isinstance(data, (int, float)) and not isinstance(data, bool) and abs(data) > NUMBER_MAX:
        raise ConfigError(f"{where}: {path} = {data}: out of range (no number in a scene may exceed {NUMBER_MAX:g})")


def check_fits_world(scene: Scene, where: str) -> None:
    """What must lie in the world does: the start area and heights, the obstacles, the camera (which sees 4 world
    diagonals far: farther than CAMERA_REACH diagonals from the centre it would show only sky)."""
    sx, sy, sz = scene.world.size_cm
    diag = math.sqrt(sx * sx + sy * sy + sz * sz)
    pop = scene.population
    if pop.area_cm is not None and (pop.area_cm[0] > sx or pop.area_cm[1] > sy):
        raise ConfigError(f"{where}: population.area_cm = {pop.area_cm}: larger than the world {[sx, sy]}")
    if pop.height_cm[1] > sz:
        raise ConfigError(f"{where}: population.height_cm = {pop.height_cm}: above the world's height {sz}")
    for i, ob in enumerate(scene.behaviour.obstacles):
        x, y, z = ob.center_cm
        if abs(x) > sx / 2 or abs(y) > sy / 2 or not -sz <= z <= sz:
            raise ConfigError(f"{where}: behaviour.obstacles.{i}.center_cm = {ob.center_cm}: outside the world (x "
                              f"within +-{sx / 2}, y within +-{sy / 2}, z within +-{sz})")
        if ob.radius_cm > diag:
            raise ConfigError(f"{where}: behaviour.obstacles.{i}.radius_cm = {ob.radius_cm}: larger than the world "
                              f"(its diagonal is {diag:.0f} cm)")
        if ob.height_cm is not None and ob.height_cm > WORLD_MAX_CM:
            raise ConfigError(f"{where}: behaviour.obstacles.{i}.height_cm = {ob.height_cm}: out of range (at most "
                              f"{WORLD_MAX_CM:g})")
    cam = scene.camera
    centre = np.array([0.0, 0.0, sz / 2])
    reach = CAMERA_REACH * diag
    for name, point in (("position_cm", cam.position_cm), ("look_at_cm", cam.look_at_cm)):
        if np.linalg.norm(np.asarray(point) - centre) > reach:
            raise ConfigError(f"{where}: camera.{name} = {point}: too far from the world (more than {CAMERA_REACH:g} "
                              f"world diagonals, {reach:.0f} cm, from its centre: the camera would see only sky)")
    if cam.mode == "fixed" and np.linalg.norm(np.subtract(cam.position_cm, cam.look_at_cm)) < 1.0:
        raise ConfigError(f"{where}: camera.position_cm = {cam.position_cm}: the camera must be at least 1 cm from "
                          f"camera.look_at_cm = {cam.look_at_cm}")
    for name in ("orbit_radius_cm", "orbit_height_cm", "follow_distance_cm"):
        value = getattr(cam, name)
        if abs(value) > reach:
            raise ConfigError(f"{where}: camera.{name} = {value}: too far from the world (more than "
                              f"{CAMERA_REACH:g} world diagonals, {reach:.0f} cm)")


def _validate(data: dict, where: str) -> LoadedScene:
    check_numbers(data, where)
    try:
        scene = Scene.model_validate(data)
    except ValidationError as err:
        raise ConfigError(format_validation_error(err, where, Scene)) from None
    from .species import parse_species

    custom = {name: parse_species(name, table, f"{where}: species") for name, table in scene.species.items()}
    for name in scene.population.mix:
        if name not in custom and name not in PRESETS:
            known = sorted(set(PRESETS) | set(custom))
            raise ConfigError(f"{where}: population.mix.{name}: unknown species {short_value(name)}"
                              f"{did_you_mean(name, known, quote=True)} (known: {', '.join(known)})")
    for name in scene.behaviour.color_preference:
        if name not in custom and name not in PRESETS:
            known = sorted(set(PRESETS) | set(custom))
            raise ConfigError(f"{where}: behaviour.color_preference.{name}: unknown species {short_value(name)}"
                              f"{did_you_mean(name, known, quote=True)} (known: {', '.join(known)})")
    from .coefficients import get_coefficients

    try:
        get_coefficients(scene.coefficients)
    except ConfigError as err:
        from .coefficients import PRESETS as COEFFICIENT_PRESETS

        raise ConfigError(f"{where}: coefficients = {short_value(scene.coefficients)}: {err}"
                          f"{did_you_mean(scene.coefficients, COEFFICIENT_PRESETS, quote=True)}") from None
    if scene.camera.mode == "follow" and scene.camera.follow_index >= sum(scene.population.mix.values()):
        raise ConfigError(f"{where}: camera.follow_index = {scene.camera.follow_index}: only "
                          f"{sum(scene.population.mix.values())} butterflies in the population")
    for i, ob in enumerate(scene.behaviour.obstacles):
        if ob.shape == "cylinder" and ob.height_cm is None:
            raise ConfigError(f"{where}: behaviour.obstacles.{i}.height_cm: missing field (cylinders need a height)")
    check_fits_world(scene, where)
    if scene.render.width % 2 or scene.render.height % 2:
        raise ConfigError(f"{where}: render.width/height = {scene.render.width}x{scene.render.height}: "
                          "must be even (H.264 with yuv420p)")
    return LoadedScene(scene, custom, where)


def load_scene(path_or_name: str | Path | None = None, overrides: dict | None = None,
               paths: dict | None = None) -> LoadedScene:
    """Loads a scene file by path, or a shipped scene by name (default: meadow), with optional overrides applied
    before validation: ``overrides`` as nested dicts merged into the top-level tables (e.g.
    ``{"render": {"fps": 24}}``), then ``paths`` as dotted field paths (e.g. ``{"render.fps": 24}``)."""
    text, where = read_scene_text(path_or_name)
    return parse_scene(text, where, overrides, paths)


def read_scene_text(path_or_name: str | Path | None = None) -> tuple[str, str]:
    """The TOML text of a scene file or shipped scene, and the name errors give it (see :func:`load_scene`)."""
    if path_or_name is None:
        path_or_name = DEFAULT_SCENE
    p = Path(path_or_name)
    shipped = resources.files("warpfly.scenes")
    if p.suffix != ".toml" and shipped.joinpath(f"{p.name}.toml").is_file():
        return shipped.joinpath(f"{p.name}.toml").read_text(encoding="utf-8"), f"{p.name}.toml"
    if p.is_dir():
        raise ConfigError(f"scene {str(path_or_name)!r}: is a folder, not a scene file")
    if p.is_file():
        try:
            return p.read_text(encoding="utf-8"), str(p)
        except UnicodeDecodeError as err:
            raise ConfigError(f"{p}: not a text file in UTF-8 (byte {err.start} is {err.object[err.start]:#04x})") from None
        except OSError as err:
            raise ConfigError(f"scene {str(path_or_name)!r}: cannot be read: {err.strerror or err}") from None
    names = sorted(x.name.removesuffix(".toml") for x in shipped.iterdir() if x.name.endswith(".toml"))
    hint = did_you_mean(p.name.removesuffix(".toml"), names, quote=True) if len(p.parts) == 1 else ""
    raise ConfigError(f"scene {str(path_or_name)!r}: no such file, and not a shipped scene ({', '.join(names)})"
                      f"{hint}")


def parse_scene(text: str, where: str, overrides: dict | None = None, paths: dict | None = None) -> LoadedScene:
    """A scene from its TOML text (``where`` names it in errors), with overrides as in :func:`load_scene`."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{where}: not valid TOML: {err}") from None
    for key, val in (overrides or {}).items():
        if isinstance(val, dict):
            data[key] = {**data.get(key, {}), **val}
        else:
            data[key] = val
    for path, val in (paths or {}).items():
        try:
            set_path(data, path, val)
        except ConfigError as err:
            raise ConfigError(f"{where}: {err}") from None
    return _validate(data, where)


def set_path(data: dict, path: str, value) -> None:
    """Sets one field by its dotted path (``"behaviour.dance_probability"``), creating the tables on the way; the
    value replaces what was there (a table value too, e.g. ``"population.mix"``)."""
    *tables, leaf = path.split(".")
    node = data
    for key in tables:
        node = node.setdefault(key, {})
        if not isinstance(node, dict):
            raise ConfigError(f"{path}: {key!r} is not a table")
    node[leaf] = value


def shipped_scenes() -> list[str]:
    return sorted(x.name.removesuffix(".toml") for x in resources.files("warpfly.scenes").iterdir()
                  if x.name.endswith(".toml"))
