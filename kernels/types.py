"""What the kernels and the Python side share: constants, closed categories and the structs of arrays.

Every kernel module and every Python module that launches kernels takes these from here, so a struct, an
enum value or a physical constant exists once. Enums are ``IntEnum``s, usable directly inside kernels
(``int(Mode.CRUISE)``). Units: the paper's CGS (cm, g, s, dyn); angles in radians inside kernels.
"""

import enum

import warp as wp

# ---------------------------------------------------------------------- compilation
MODULE_OPTIONS = {
    "enable_backward": False,
    # The CPU compile: Warp's flags plus FMA contraction across statements. Warp's generated C++ has one
    # operation per statement, where clang's default contracts nothing; a fused multiply-add rounds once.
    "cpu_compiler_flags": (wp.config.cpu_compiler_flags or "-march=native") + " -ffp-contract=fast",
}
"""Every kernel module's options (``wp.set_module_options(MODULE_OPTIONS)``)."""

# ---------------------------------------------------------------------- time and physics
SUBSTEPS_PER_SECOND = 12000
"""The paper's model rate (section 5): explicit-Euler substeps per simulated second."""
DT = 1.0 / SUBSTEPS_PER_SECOND
"""The paper's time step [s]."""

GRAVITY = wp.constant(980.0)  # [cm/s^2]
RHO_AIR = wp.constant(1.2e-3)  # air density [g/cm^3]
MAX_SPEED = wp.constant(5000.0)  # [cm/s]: faster than this is numerical blow-up, not flight
# The controller's decision (target angles, altitude mode, eq. 10-14) is re-evaluated every CONTROL_INTERVAL
# substeps (3 kHz; the paper does not say at which rate its controller runs), and at once when a control point
# is reached. The reach test, the turn (at the turning rate) and the physics run every substep.
CONTROL_INTERVAL = wp.constant(4)
BRAKE_GAIN = wp.constant(0.7853981)  # speed control: head-up offset at twice the speed limit [rad] (45 deg)
NO_FLOWER = wp.constant(-1)  # BehaviourData.flower / last_flower when there is none


# ---------------------------------------------------------------------- closed categories
class Mode(enum.IntEnum):
    """Flight mode of a butterfly (section 4.1), recorded per frame in trajectories."""

    CLIMB = 0  # psi_up < psi_v <= 90: maximum amplitude and frequency, offset (13)
    CRUISE = 1  # psi_down <= psi_v <= psi_up: interpolated amplitude (10), frequency (11), offset (12)
    DESCEND = 2  # psi_drop <= psi_v < psi_down: minimum amplitude and frequency, offset (14)
    DIVE = 3  # psi_v < psi_drop (species with psi_drop): wings held at up_max, frequency 0
    GLIDE = 4  # gliding species in cruise above the upper target speed: wings held horizontal
    MANUAL = 5  # no control points: amplitude, frequency, offset and yaw come from the caller
    PERCHED = 6  # standing on a flower (behaviour): no flight, wings slowly opening and closing


class Behaviour(enum.IntEnum):
    """What a butterfly is doing (kernels/behaviour.py), recorded per frame in trajectories."""

    SEARCH = 0  # flying about, about to choose a flower
    APPROACH = 1  # flying to a chosen flower, slowing down near it
    FEEDING = 2  # landed on the flower head, feeding
    TAKEOFF = 3  # leaving a flower upwards
    DANCE = 4  # chasing / spiralling around a partner (courtship dance)


class PitchModel(enum.IntEnum):
    """How the body pitch is found (kernels/flight.py, ``pitch_dynamics``)."""

    PRESCRIBED = 0  # the paper: offset + the pitching function of the beat phase
    DYNAMIC = 1  # a state: the wings' moment about the centre of mass plus a drive towards offset + pitching


class ControlKind(enum.IntEnum):
    """What steers a swarm's butterflies (warpfly.sim.Control.kind): the flight kernel is specialised on it."""

    POINTS = 0  # every butterfly follows its control points (section 4.1)
    MANUAL = 1  # none has control points: amplitude, frequency, offset and yaw from the caller
    MIXED = 2  # some of each


class Coefficients(enum.IntEnum):
    """Lift/drag characteristic-function models (kernels/aero.py)."""

    DICKINSON1999 = 0
    WANG2004 = 1
    TABLE = 2


# ---------------------------------------------------------------------- the model (what does not change)
@wp.struct
class LiftDrag:
    """The lift/drag model the kernels evaluate (kernels/aero.py; packed by warpfly.sim.model): its
    :class:`Coefficients` kind, C_l and C_d on alpha = 0, 1, ..., 90 deg, and for the Wang 2004 form its three
    numbers taken from those tables once (2 C_l(45 deg), C_d(0), C_d(90 deg) - C_d(0)), not per substep."""

    kind: int
    cl: wp.array(dtype=float)
    cd: wp.array(dtype=float)
    wang: wp.vec3


@wp.struct
class SpeciesParams:
    """One species, radians and CGS (packed from :class:`warpfly.species.Species` by warpfly.sim.model)."""

    mass: float  # [g]
    wing_area: float  # one wing [cm^2]
    wing_length: float  # [cm]
    k_p: float  # wing shape coefficient [-]
    pitch_up: float  # [rad]
    pitch_down: float  # [rad]
    k_offset: float  # [-]
    turn_rate: float  # [rad/s]
    phi_max: float  # [rad]
    flap_max_up: float  # [rad]
    flap_max_down: float  # [rad]
    flap_min_up: float  # [rad]
    flap_min_down: float  # [rad]
    feather_up: float  # [rad]
    feather_down: float  # [rad]
    freq_max: float  # [Hz]
    freq_min: float  # [Hz]
    can_glide: int
    glide_upper: float  # [cm/s]
    glide_lower: float  # [cm/s]
    can_dive: int
    psi_up: float  # [rad]
    psi_down: float  # [rad]
    psi_drop: float  # [rad]
    downstroke_fraction: float  # [-]
    flap_cycloid: float  # blend of cosine (0) and cycloid (1) flapping easing [-]
    feather_lead: float  # [periods]
    feather_sharpness: float  # exponent of the feathering plateau [-]
    pitch_lag: float  # [periods]
    offset_rate: float  # slew rate of the offset angle [rad/s]
    pitch_dynamic: int  # 0: body pitch prescribed (offset + pitching); 1: a state driven by moments (PitchModel)
    pitch_stiffness: float  # dynamic: omega_n^2 of the pitch drive towards offset + pitching [1/s^2]
    pitch_damping_rate: float  # dynamic: 2 zeta omega_n [1/s] (from the species' damping ratio zeta)
    pitch_arm: float  # dynamic: the wings' force point ahead of the centre of mass along the body axis [cm]
    pitch_inv_inertia: float  # dynamic: 1 / the body's moment of inertia about the pitch axis [1/(g cm^2)]


@wp.struct
class WorldBounds:
    """Hard constraints of the world: the ground and solid obstacles (spheres and vertical cylinders)."""

    ground_z: float  # [cm]
    obstacles: wp.array(dtype=wp.vec4)  # centre [cm] (cylinders: centre of the base), radius [cm]
    obstacle_height: wp.array(dtype=float)  # cylinders: height above the base [cm]; spheres: < 0
    n_obstacles: int
    limit: float  # |x|, |y| or |z| beyond this is numerical blow-up, not flight [cm]


# ---------------------------------------------------------------------- the state (what changes)
@wp.struct
class SwarmState:
    """What changes, one entry per butterfly (structure of arrays)."""

    pos: wp.array(dtype=wp.vec3)  # centre of mass [cm]
    vel: wp.array(dtype=wp.vec3)  # [cm/s]
    phase: wp.array(dtype=float)  # beat phase tau in [0, 1), 0 = top of the stroke
    stroke_from: wp.array(dtype=float)  # flapping angle at the start of the current half stroke [rad]
    stroke_to: wp.array(dtype=float)  # flapping angle at its end [rad]
    stroke_freq: wp.array(dtype=float)  # beat frequency of the current half stroke [Hz]
    held: wp.array(dtype=int)  # 1: wings held still (phase frozen at a half-stroke boundary)
    yaw: wp.array(dtype=float)  # heading [rad], 0 = +x, counter-clockwise seen from above
    offset: wp.array(dtype=float)  # offset angle of the body pitch [rad]
    mode: wp.array(dtype=int)  # Mode
    sharp: wp.array(dtype=int)  # 1: sharp turn in progress (this downstroke)
    cp_index: wp.array(dtype=int)  # index of the current control point in the butterfly's sequence
    cp_passed: wp.array(dtype=int)  # control points reached so far
    cmd: wp.array(dtype=wp.vec4)  # the controller's last decision: up, down [rad], frequency [Hz], offset [rad]
    cmd_hold: wp.array(dtype=int)  # ... wings held (dive, glide): 1, and -1 before the first decision
    cmd_hold_angle: wp.array(dtype=float)  # ... [rad]
    bearing: wp.array(dtype=float)  # phi_h at the last decision, minus the turns since [rad]
    # outputs of the last substep (for trajectories and rendering)
    flap: wp.array(dtype=float)  # flapping angle [rad]
    feather: wp.array(dtype=float)  # feathering angle [rad]
    pitch: wp.array(dtype=float)  # body pitch [rad]: offset + pitching, or (dynamic pitch) the state
    status: wp.array(dtype=int)  # 0 ok, 1 blown up (NaN, speed above MAX_SPEED or position beyond bounds.limit)
    pitch_rate: wp.array(dtype=float)  # dynamic pitch: d(pitch)/dt [rad/s] (0 while prescribed)
    blowup_substep: wp.array(dtype=int)  # the substep of its launch (1-based) after which it blew up; 0: none


# ---------------------------------------------------------------------- the control (what steers)
@wp.struct
class SwarmControl:
    """What steers: control-point sequences (CSR) and the manual inputs, one entry per butterfly."""

    cp_points: wp.array(dtype=wp.vec4)  # all sequences back to back: centre [cm], radius [cm]
    cp_start: wp.array(dtype=int)  # first point of butterfly i's sequence in cp_points
    cp_count: wp.array(dtype=int)  # number of points (0: manual control)
    cp_loop: wp.array(dtype=int)  # 1: after the last point, start again at the first
    up: wp.array(dtype=float)  # manual: upper flapping angle [rad]
    down: wp.array(dtype=float)  # manual: lower flapping angle [rad]
    freq: wp.array(dtype=float)  # manual: beat frequency [Hz]
    offset: wp.array(dtype=float)  # manual: offset angle [rad]
    yaw: wp.array(dtype=float)  # manual: heading [rad]
    hold: wp.array(dtype=int)  # manual: 1 = hold the wings still at hold_angle
    hold_angle: wp.array(dtype=float)  # manual, and perched: wing angle [rad]
    speed_limit: wp.array(dtype=float)  # [cm/s]; above it the controller raises the head to brake (<= 0: none)
    perch: wp.array(dtype=int)  # 1: standing (on a flower): no flight; the wings follow hold_angle


# ---------------------------------------------------------------------- behaviours (kernels/behaviour.py)
@wp.struct
class BehaviourData:
    """Per-butterfly behaviour state (structure of arrays)."""

    state: wp.array(dtype=int)  # Behaviour
    flower: wp.array(dtype=int)  # flower being approached / fed on, or NO_FLOWER
    last_flower: wp.array(dtype=int)  # the flower fed on last (a butterfly goes on to another)
    partner: wp.array(dtype=int)  # dance partner, or -1
    timer: wp.array(dtype=float)  # seconds left in the current state [s]
    passed_seen: wp.array(dtype=int)  # cp_passed when the current target was set
    feeds: wp.array(dtype=int)  # landings so far
    pref_color: wp.array(dtype=wp.vec3)  # preferred flower colour (its species'), RGB in [0, 1]
    pref_weight: wp.array(dtype=float)  # weight of that preference (0: none)
    cruise_speed: wp.array(dtype=float)  # speed far from targets [cm/s]
    closed_angle: wp.array(dtype=float)  # wings folded up while feeding [rad]


@wp.struct
class Flowers:
    """The flowers the behaviours visit (static but for their occupancy)."""

    head: wp.array(dtype=wp.vec3)  # landing point: centre of the flower head, on top [cm]
    radius: wp.array(dtype=float)  # head radius [cm]
    stem_top: wp.array(dtype=float)  # [cm]
    color: wp.array(dtype=wp.vec3)  # RGB in [0, 1]
    capacity: wp.array(dtype=int)  # butterflies that can feed at once
    occupancy: wp.array(dtype=int)  # butterflies feeding now (atomic)
    count: int


@wp.struct
class BehaviourParams:
    """The behaviours' settings (the scene's [behaviour] table, CGS and seconds)."""

    frame_dt: float  # [s]
    seed: int
    half_extent: wp.vec3  # world: |x| <= hx, |y| <= hy, 0 <= z <= hz [cm]
    fly_low: float  # lowest cruising height [cm]
    fly_high: float  # highest [cm]
    slowdown: float  # start slowing down this far from a flower [cm]
    separation: float  # [cm]
    neighbour_radius: float  # [cm]
    flower_search: float  # radius of the flower query [cm]
    dance_probability: float  # chance per take-off to chase a neighbour [-]
    attraction: float  # pull towards the same species' centroid [-]
    feed_min: float  # [s]
    feed_max: float  # [s]
    takeoff_seconds: float  # climbing away from a flower before choosing again [s]
    takeoff_climb: float  # ... towards this height above the flower [cm]
    approach_timeout: float  # give up a flower not reached in this time [s]
    approach_min_speed: float  # the speed limit close to a flower [cm/s]
    dance_min: float  # dance duration range [s]
    dance_max: float
    dance_radius: float  # radius of the spiral around the partner [cm]
    dance_height: float  # its vertical amplitude [cm]
    dance_rate: float  # turns of the spiral per second [1/s]
    dance_speed: float  # speed limit while dancing [cm/s]
    search_step: float  # no flower found: the next random target this far away, at most [cm]
    obstacle_margin: float  # steer around an obstacle closer than this [cm]
    stem_clearance: float  # keep this far from a stem below its flower [cm]
