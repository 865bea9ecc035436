"""Hard contacts of a butterfly with the world (not in the paper, whose free flight touches nothing): the ground
plane and the obstacles (spheres and vertical cylinders), after each explicit-Euler substep of kernels/flight.py."""

import warp as wp

from .types import MODULE_OPTIONS, WorldBounds

wp.set_module_options(MODULE_OPTIONS)


@wp.func
def push_out(p: wp.vec3, v: wp.vec3, bounds: WorldBounds):
    """Keeps a butterfly out of the ground and the obstacles: projects p onto the surface it entered and
    removes the velocity component into it (an inelastic contact; the paper's free flight has no contact)."""
    q = p
    u = v
    if q[2] < bounds.ground_z:
        q = wp.vec3(q[0], q[1], bounds.ground_z)
        if u[2] < 0.0:
            u = wp.vec3(u[0], u[1], 0.0)
    for k in range(bounds.n_obstacles):
        ob = bounds.obstacles[k]
        c = wp.vec3(ob[0], ob[1], ob[2])
        h = bounds.obstacle_height[k]
        d = q - c
        if h < 0.0:  # sphere
            dist = wp.length(d)
            if dist < ob[3] and dist > 1.0e-6:
                nrm = d / dist
                q = c + nrm * ob[3]
                vn = wp.dot(u, nrm)
                if vn < 0.0:
                    u = u - nrm * vn
        elif d[2] >= 0.0 and d[2] <= h:  # vertical cylinder
            dist = wp.sqrt(d[0] * d[0] + d[1] * d[1])
            if dist < ob[3] and dist > 1.0e-6:
                nrm = wp.vec3(d[0] / dist, d[1] / dist, 0.0)
                q = wp.vec3(c[0] + nrm[0] * ob[3], c[1] + nrm[1] * ob[3], q[2])
                vn = wp.dot(u, nrm)
                if vn < 0.0:
                    u = u - nrm * vn
    return q, u
