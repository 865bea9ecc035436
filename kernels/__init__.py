"""Warp kernels of warpfly (installed as ``warpfly.kernels``).

One idea per module: :mod:`.kinematics` (wing and body motion, section 3.2.1), :mod:`.aero` (forces on a wing,
section 3.2.2, eq. 1-5), :mod:`.control` (behaviour control, section 4.1, eq. 10-14), :mod:`.flight` (the fused
substep kernel: forces at the centre of mass and explicit Euler, section 3.2.3, eq. 6-9), :mod:`.poses`
(instance transforms for rendering). Inside kernels all angles are radians and all units CGS.
"""

import warp as _wp

# No start-up banner or per-module compile lines from warpfly's commands (Warp 1.19 replaced config.quiet
# by config.log_level); lower it again (wp.config.log_level = wp.LOG_INFO) to see them.
_wp.config.log_level = _wp.LOG_WARNING
