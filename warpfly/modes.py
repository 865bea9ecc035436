"""Closed categories shared by Python and the kernels (IntEnums are usable directly inside Warp kernels)."""

import enum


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
    """What a butterfly is doing (warpfly.behaviour), recorded per frame in trajectories."""

    SEARCH = 0  # flying about, about to choose a flower
    APPROACH = 1  # flying to a chosen flower, slowing down near it
    FEEDING = 2  # landed on the flower head, feeding
    TAKEOFF = 3  # leaving a flower upwards
    DANCE = 4  # chasing / spiralling around a partner (courtship dance)
    WANDER = 5  # following looped random waypoints (scene behaviour.mode = "wander")


class Turn(enum.IntEnum):
    """Heading mode (section 4.1)."""

    TURN = 0  # |phi_h| < phi_max: yaw towards the target at the turning rate
    SHARP = 1  # |phi_h| >= phi_max: face the target within one downstroke


class Coefficients(enum.IntEnum):
    """Lift/drag characteristic-function models (kernels/aero.py)."""

    DICKINSON1999 = 0
    WANG2004 = 1
    TABLE = 2
