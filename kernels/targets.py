"""Per-frame target placement for experiments and behaviours."""

import warp as wp

from .types import MODULE_OPTIONS

wp.set_module_options(MODULE_OPTIONS)


@wp.kernel
def lead_targets(
    # Data in:
    pos: wp.array(dtype=wp.vec3),
    course: wp.array(dtype=wp.vec4),  # per butterfly: course height z0 [cm], lateral y0 [cm], lead [cm], radius [cm]
    cp_start: wp.array(dtype=int),
    # Data out:
    cp_points: wp.array(dtype=wp.vec4),
):
    """A straight level course along +x: each butterfly's (single) control point is kept ``lead`` cm ahead of it
    on the line y = y0, z = z0, so the controller steers back onto the course and holds its height."""
    i = wp.tid()
    c = course[i]
    p = pos[i]
    cp_points[cp_start[i]] = wp.vec4(p[0] + c[2], c[1], c[0], c[3])
