"""Where a perched butterfly is drawn (issue 30): standing on top of its flower's head, wings closed upright.

The simulation stands a perched butterfly at its flower's head point (kernels/behaviour.py: the stem's top and
half a centimetre), inside a tulip's cup or a sunflower's disc as the meshes are drawn. The renderer finds that
flower (the one whose head point is within PERCH_MATCH_CM of it, through a column grid built once) and draws the
butterfly on the head's top point in the head's frame (:class:`Perches`, written by warpfly/render/instances.py
from the head mesh), its body ``Family.perch_lift`` above it, its wings closed upright over the body (opening as
far from upright as the simulation's wings open from folded). The simulation is not touched.
"""

import warp as wp

from .grid import ColumnGrid, query_columns, row_range
from .transforms import rot_x, rot_z, translate
from .types import MODULE_OPTIONS, Mode

wp.set_module_options(MODULE_OPTIONS)

PERCH_MATCH_CM = wp.constant(0.5)  # a perched butterfly's flower: its head point this near in x, y [cm] ...
PERCH_MATCH_Z_CM = wp.constant(3.0)  # ... and in z
PERCH_ROOT_Y = wp.constant(0.25)  # closed wings: their roots this share of the flying spread apart
HALF_PI = wp.constant(1.5707963)


@wp.struct
class Perches:
    """The flowers a perched butterfly may stand on (``count`` 0: none; butterflies are drawn where they are)."""

    count: int
    grid: ColumnGrid  # over ``at``
    at: wp.array(dtype=wp.vec3)  # each flower's head point as the flowers' layout has it (x, y, stem height) [cm]
    frame: wp.array(dtype=wp.mat44)  # each flower's perch: origin the head's top point, z along the head's axis


@wp.func
def perch_flower(pr: Perches, p: wp.vec3, mode: int):
    """The flower a butterfly at ``p`` in flight mode ``mode`` stands on: -1 unless perched on one."""
    if mode != int(Mode.PERCHED):
        return -1
    g = pr.grid
    cx0, cx1, cy0, cy1 = query_columns(g, p, PERCH_MATCH_CM)
    best = int(-1)
    near = float(PERCH_MATCH_CM)
    for cy in range(cy0, cy1 + 1):
        lo, hi = row_range(g, cy, cx0, cx1)
        for k in range(lo, hi):
            f = g.ids[k]
            q = pr.at[f]
            d = wp.length(wp.vec2(q[0] - p[0], q[1] - p[1]))
            if d < near and wp.abs(q[2] - p[2]) < PERCH_MATCH_Z_CM:
                best = f
                near = d
    return best


@wp.func
def perched_matrices(pr: Perches, f: int, yaw: float, flap: float, closed: float, lift: float, rt: wp.vec3):
    """Body, left and right wing of a butterfly standing on flower ``f``: its body ``lift`` [cm] above the head's
    top, turned by ``yaw``; its wings upright, opened by as much as ``flap`` is below the ``closed`` angle [rad]."""
    body = pr.frame[f] * translate(wp.vec3(0.0, 0.0, lift)) * rot_z(yaw)
    phi = HALF_PI - wp.max(closed - flap, 0.0)
    y = rt[1] * PERCH_ROOT_Y
    left = body * translate(wp.vec3(rt[0], y, rt[2])) * rot_x(phi)
    right = body * translate(wp.vec3(rt[0], -y, rt[2])) * rot_x(-phi)
    return body, left, right
