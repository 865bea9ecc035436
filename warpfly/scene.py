"""Scene files (TOML): world, flowers, population, behaviour, camera, render settings and custom species.

Everything is validated before any work starts; errors name the file, the field path and the bad value
(unknown key, wrong type, out of range, a flower outside the world, an unknown species, ...). Shipped scenes
live in ``scenes/`` (installed as ``warpfly.scenes``); ``warpfly render`` with no argument uses
``meadow.toml``. A user can copy a shipped scene and change it.
"""

from __future__ import annotations

import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from .assets.flower_kinds import DEFAULT_COLORS, FLOWER_GEOMETRY, FLOWER_KINDS
from .errors import ConfigError
from .options import SEED_MAX
from .species import PRESETS, Species, did_you_mean, format_validation_error, short_value

DEFAULT_SCENE = "meadow"
# warpfly.coefficients.DEFAULT, named here so that reading a scene imports no Warp (a fast start, and an error in a
# scene file before any work); tests/test_first_minutes.py checks that the two agree
DEFAULT_COEFFICIENTS = "wang2004_re1000"

WORLD_MIN_CM, WORLD_MAX_CM = 10.0, 1.0e6  # a world from 10 cm to 10 km a side
NUMBER_MAX = 1.0e12  # no number in a scene means more (float32, what the kernels compute in, overflows at 3.4e38)
CAMERA_REACH = 2.0  # world diagonals: a camera farther from the world's centre sees nothing but sky
Seed = Annotated[int, Field(ge=0, le=SEED_MAX)]
Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Vec2 = Annotated[list[float], Field(min_length=2, max_length=2)]
Color = Annotated[list[Annotated[float, Field(ge=0, le=1)]], Field(min_length=3, max_length=3)]
Range = Annotated[list[float], Field(min_length=2, max_length=2)]


class _Strict(BaseModel):
    # strict: no number read from a boolean or a string; finite: no NaN or infinity anywhere
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


def _check_range(name: str, r: list[float], lo: float | None = None):
    if r[0] > r[1]:
        raise ValueError(f"{name} = {r}: the first value must not exceed the second")
    if lo is not None and r[0] < lo:
        raise ValueError(f"{name} = {r}: values must be at least {lo}")


class World(_Strict):
    """The world box: x in [-size_x/2, size_x/2], y likewise, z in [0, size_z] (the ground is z = 0) [cm]."""

    size_cm: Annotated[list[Annotated[float, Field(ge=WORLD_MIN_CM, le=WORLD_MAX_CM)]],
                       Field(min_length=3, max_length=3)] = [1000.0, 1000.0, 400.0]
    sky_color: Color = [0.62, 0.78, 0.95]
    ground_color: Color = [0.36, 0.55, 0.22]
    # the look (warpfly/render/look.py): sky, sun, haze, wind, grass, trees
    sky_horizon_color: Color = Field([0.83, 0.89, 0.95], description="the sky at the horizon (sky_color: at the zenith)")
    ground_dry_color: Color = Field([0.60, 0.57, 0.30], description="the grass's dry patches (ground_color: the lush grass)")
    sun_elevation_deg: float = Field(42.0, ge=5, le=90, description="the sun's height above the horizon [deg]")
    sun_azimuth_deg: float = Field(-60.0, ge=-360, le=360, description="where the sun is, from +x towards +y [deg]")
    sun_color: Color = [1.0, 0.95, 0.86]
    sun_intensity: float = Field(2.0, gt=0, le=20, description="direct sunlight on a surface facing the sun [-]")
    sky_light: float = Field(0.5, ge=0, le=5, description="light from the sky and the ground around [-]")
    haze_distance_cm: float = Field(6000.0, gt=0, description="distance at which the haze hides 63 % of a colour [cm]")
    wind_sway_cm: float = Field(2.0, ge=0, le=50, description="how far plants lean in the wind per metre of height [cm]")
    wind_gust_hz: float = Field(0.35, ge=0, le=10, description="gusts of wind passing a plant per second [Hz]")
    wind_direction_deg: float = Field(20.0, ge=-360, le=360, description="where the wind blows to, from +x towards +y [deg]")
    grass_tufts_per_m2: float = Field(14.0, ge=0, le=400, description="tufts of grass over the flower field's area [1/m^2]")
    tree_canopies: bool = Field(True, description="cylinder obstacles are drawn as trees (the trunk is the obstacle)")


class Flower(_Strict):
    kind: Literal[FLOWER_KINDS]  # type: ignore[valid-type]
    position_cm: Vec2
    height_cm: float = Field(40.0, gt=0, le=500)
    color: Color | None = None
    capacity: int = Field(1, ge=1, le=100, description="butterflies that can feed on it at once")


class FlowerField(_Strict):
    """A procedural field of flowers (uniform over an area, seeded), and/or an explicit list."""

    count: int = Field(0, ge=0, le=1_000_000)
    seed: Seed = 0
    area_cm: Vec2 | None = None  # default: 90 % of the world
    kinds: list[Literal[FLOWER_KINDS]] = list(FLOWER_KINDS)  # type: ignore[valid-type]
    colors: list[Color] | None = None  # a palette to draw from (default: each kind's own colour)
    height_cm: Range = [25.0, 60.0]
    capacity: int = Field(1, ge=1, le=100)
    explicit: list[Flower] = []

    @model_validator(mode="after")
    def _ranges(self):
        _check_range("height_cm", self.height_cm, lo=1.0)
        if not self.kinds:
            raise ValueError("kinds = []: name at least one flower kind")
        if self.area_cm is not None and min(self.area_cm) <= 0:
            raise ValueError(f"area_cm = {self.area_cm}: must be positive")
        return self


class Population(_Strict):
    """Who flies: counts per species (presets or the scene's own [species.*]), where they start."""

    mix: dict[str, Annotated[int, Field(ge=0, le=100_000_000)]] = {"ageha": 10}
    seed: Seed = 0
    area_cm: Vec2 | None = None  # initial horizontal spread (default: 80 % of the world)
    height_cm: Range = [60.0, 200.0]

    @model_validator(mode="after")
    def _check(self):
        if sum(self.mix.values()) <= 0:
            raise ValueError(f"mix = {self.mix}: the population needs at least one butterfly")
        _check_range("height_cm", self.height_cm, lo=1.0)
        if self.area_cm is not None and min(self.area_cm) <= 0:
            raise ValueError(f"area_cm = {self.area_cm}: must be positive")
        return self


class Obstacle(_Strict):
    shape: Literal["sphere", "cylinder"]
    center_cm: Vec3
    radius_cm: float = Field(gt=0)
    height_cm: float | None = Field(None, gt=0, description="cylinders: height above center_cm[2]")


class Behaviour(_Strict):
    """What the swarm does on top of the paper's controller (section 9 of MODEL.md: future work)."""

    mode: Literal["wander", "visit"] = "visit"
    waypoints: int = Field(8, ge=1, le=64, description="wander: control points per butterfly (looped)")
    waypoint_radius_cm: float = Field(15.0, gt=0, description="wander: radius of those control points [cm]")
    feed_seconds: Range = Field([2.0, 6.0], description="time on a flower, drawn from this range [s]")
    approach_slowdown_cm: float = Field(60.0, ge=0, description="start slowing down this far from a flower [cm]")
    approach_min_speed_cm_s: float = Field(40.0, gt=0, description="the speed limit close to a flower [cm/s]")
    approach_timeout_s: float = Field(25.0, gt=0, description="give up a flower not reached in this time [s]")
    cruise_speed_cm_s: float = Field(250.0, gt=0, description="speed far from a flower, where slowing down starts [cm/s]")
    flower_search_cm: float = Field(150.0, gt=0, description="flowers are chosen among those this close [cm]")
    search_step_cm: float = Field(100.0, gt=0, description="no flower near: the next random target this far, at most [cm]")
    takeoff_seconds: float = Field(1.2, gt=0, description="climbing away from a flower before the next choice [s]")
    takeoff_climb_cm: float = Field(60.0, ge=0, description="... towards this height above the flower [cm]")
    separation_cm: float = Field(6.0, ge=0, description="closest approach between two butterflies [cm]")
    neighbour_radius_cm: float = Field(40.0, gt=0, description="neighbours (attraction, dance partners) within [cm]")
    dance_probability: float = Field(0.3, ge=0, le=1, description="chance per take-off to chase a neighbour")
    dance_seconds: Range = Field([2.0, 5.0], description="duration of a dance, drawn from this range [s]")
    dance_radius_cm: float = Field(12.0, gt=0, description="radius of the spiral around the partner [cm]")
    dance_height_cm: float = Field(8.0, ge=0, description="vertical amplitude of the spiral [cm]")
    dance_turns_per_s: float = Field(1.2, gt=0, description="turns of the spiral per second [1/s]")
    dance_speed_cm_s: float = Field(180.0, gt=0, description="speed limit while dancing [cm/s]")
    attraction: float = Field(0.2, ge=0, le=1, description="pull towards butterflies of the same species")
    obstacle_margin_cm: float = Field(25.0, gt=0, description="steer around an obstacle closer than this [cm]")
    stem_clearance_cm: float = Field(8.0, gt=0, description="keep this far from a stem below its flower [cm]")
    color_preference: dict[str, Color] = {}  # species -> preferred flower colour
    obstacles: list[Obstacle] = []

    @model_validator(mode="after")
    def _ranges(self):
        _check_range("feed_seconds", self.feed_seconds, lo=0.0)
        _check_range("dance_seconds", self.dance_seconds, lo=0.0)
        return self


class Camera(_Strict):
    mode: Literal["fixed", "orbit", "follow", "flyby"] = "orbit"
    position_cm: Vec3 = [0.0, -700.0, 250.0]  # fixed
    look_at_cm: Vec3 = [0.0, 0.0, 60.0]  # fixed and orbit
    fov_deg: float = Field(50.0, gt=1, lt=170)
    orbit_radius_cm: float = Field(650.0, ge=1.0)
    orbit_height_cm: float = 220.0
    orbit_period_s: float = Field(40.0, gt=0)
    follow_index: int = Field(0, ge=0)
    follow_distance_cm: float = Field(40.0, gt=0)
    # follow: a camera on critically damped springs (warpfly/render/camera.py)
    follow_height_cm: float = Field(20.0, ge=-100, le=1000, description="follow: the camera's height above its butterfly [cm]")
    follow_lag_s: float = Field(0.45, gt=0, le=10, description="follow: time constant of the camera position's spring [s]")
    look_lag_s: float = Field(0.15, gt=0, le=10, description="follow: time constant of the look-at point's spring [s]")
    frame_box: float = Field(0.35, gt=0, le=1, description="follow: the butterfly stays within this share of the "
                             "half-width and half-height around the centre [-]")
    # flyby: along a spline through path_cm, looking ahead along it
    path_cm: list[Vec3] = Field([], description="flyby: the points the camera passes (at least 2) [cm]; "
                                "default: a loop through the population's area")
    path_seconds: float | None = Field(None, gt=0, description="flyby: time to travel the whole path [s] (default: "
                                       "the clip's length)")
    look_ahead_cm: float = Field(250.0, gt=0, description="flyby: the camera looks at the path this far ahead [cm]")
    look_height_cm: float | None = Field(None, description="flyby: ... at this height (default: the camera's) [cm]")

    @model_validator(mode="after")
    def _path(self):
        if len(self.path_cm) == 1:
            raise ValueError(f"path_cm = {self.path_cm}: a path needs at least 2 points")
        for a, b in zip(self.path_cm, self.path_cm[1:]):
            if a == b:
                raise ValueError(f"path_cm: the point {a} is repeated: consecutive points must differ")
        return self


class Render(_Strict):
    width: int = Field(1280, ge=16, le=7680)
    height: int = Field(720, ge=16, le=4320)
    fps: float = Field(30.0, gt=0, le=240)
    seconds: float = Field(10.0, gt=0, le=36000)
    shadows: bool = True  # the sun's shadows (shadow_* below)
    detail: Literal["auto", "high", "low"] = "auto"  # butterfly meshes; auto: level of detail by size on screen
    # how the far level (butterflies and flowers a few pixels wide) is drawn: "splat" (rasterised by a Warp kernel into
    # the frame GL drew), "merged" (one GL mesh written by the kernel), "instanced"; auto: splat on CUDA, else instanced
    far: Literal["auto", "instanced", "merged", "splat"] = "auto"
    # multisample anti-aliasing: samples per pixel (0: off; on a software renderer 4x costs ~1.7x the draw time)
    samples: Literal[0, 2, 4, 8] = 4
    # H.264 encoder: libx264 on the CPU, or h264_nvenc on an NVIDIA GPU's video encoder (through the bundled ffmpeg;
    # refused before any work where the card or its driver cannot open it). crf: constant rate factor (lower =
    # better, 18-28 usual; NVENC's constant quality -cq on the same scale); preset: libx264's speed preset (NVENC:
    # the matching p1-p7). The encoder runs beside the frame loop, but at 1080p with busy frames it can be the
    # slowest stage ("encode wait")
    encoder: Literal["libx264", "h264_nvenc"] = "libx264"
    crf: int = Field(20, ge=0, le=51)
    preset: Literal["ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow", "slower",
                    "veryslow"] = "veryfast"
    # shadows (`shadows` above): the sun's shadow map covers what the camera sees up to shadow_distance_cm
    shadow_map_px: Literal[512, 1024, 2048, 4096] = Field(2048, description="shadow map size [texels per side]")
    shadow_distance_cm: float = Field(1500.0, gt=0, description="shadows are drawn up to this far from the camera [cm]")
    shadow_softness_cm: float = Field(0.6, ge=0, le=100, description="width of a shadow's soft edge [cm]")
    # motion blur: butterflies drawn at blur_poses sub-frame poses over the shutter (0 deg: none)
    shutter_deg: float = Field(180.0, ge=0, le=360, description="exposure per frame as a shutter angle (360: the whole "
                               "frame interval) [deg]; 0: no motion blur")
    blur_poses: Literal[2, 4, 8, 16, 32] = Field(8, description="sub-frame poses of a butterfly per frame")


class Scene(_Strict):
    name: str = "scene"
    world: World = World()
    flowers: FlowerField = FlowerField()
    population: Population = Population()
    behaviour: Behaviour = Behaviour()
    camera: Camera = Camera()
    render: Render = Render()
    coefficients: str = DEFAULT_COEFFICIENTS  # the lift/drag preset (warpfly.coefficients.DEFAULT)
    species: dict[str, dict] = {}  # custom species, validated separately (by Table 2 fields)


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


def layout_flowers(scene: Scene, where: str) -> dict[str, np.ndarray]:
    """Flower positions (x, y), heights, kinds (index into FLOWER_KINDS), colours, capacities, head radii."""
    f = scene.flowers
    sx, sy, _ = scene.world.size_cm
    ax, ay = f.area_cm or [0.9 * sx, 0.9 * sy]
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
    radii = np.array([FLOWER_GEOMETRY[FLOWER_KINDS[k]].head_radius for k in kinds])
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
        farea = fl.area_cm or [0.9 * sx, 0.9 * sy]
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
