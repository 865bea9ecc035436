"""The scene file's schema: pydantic models of the world, flowers, population, behaviour, camera and render
settings, strict (no number read from a boolean or a string, nothing not finite) and bounded field by field.
:mod:`warpfly.scene` reads files into them."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from .assets.flower_kinds import FLOWER_KINDS
from .limits import NUMBER_MAX, SEED_MAX

__all__ = ["CAMERA_REACH", "DEFAULT_COEFFICIENTS", "NUMBER_MAX", "WORLD_MAX_CM", "Behaviour", "Camera", "Flower",
           "FlowerField", "Obstacle", "Population", "Render", "Scene", "World"]

# warpfly.coefficients.DEFAULT, named here so that reading a scene imports no Warp (a fast start, and an error in a
# scene file before any work); tests/test_first_minutes.py checks that the two agree
DEFAULT_COEFFICIENTS = "wang2004_re1000"

WORLD_MIN_CM, WORLD_MAX_CM = 10.0, 1.0e6  # a world from 10 cm to 10 km a side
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
    # multisample anti-aliasing: samples per pixel (0: off; what it costs: BENCHMARKS.md, the default render)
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
    plant_variation: bool = Field(True, description="each flower's stem leans and bows its own way, with 2-3 leaves "
                                  "(false: straight stems, two leaves each); the renderer's and the export's")
    ambient_occlusion: bool = Field(True, description="the ground darker around what stands on it (stems, grass, "
                                    "rocks, trunks; baked once per render)")
    terrain: bool = Field(True, description="hills rising beyond the flown area (flat over it) with a tree line on "
                          "them (false: a flat ground plane to the horizon); the renderer's")
    grass_variation: bool = Field(True, description="denser grass near the camera thinning with distance, each "
                                  "tuft's hue and value its own (false: one tier of one colour)")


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

