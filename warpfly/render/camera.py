"""The camera: where it is at a time for its mode (fixed, orbit, follow), its lens, and what it sees (the view
frustum's planes and the view-projection matrix), plus GL's window depth back to distances."""

from __future__ import annotations

import math

import numpy as np

import pyrender

from ..scene import Camera

ZNEAR_CM = 1.0


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Camera-to-world pose for pyrender (the camera looks along its -z, +y up)."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    z = eye - target
    z /= np.linalg.norm(z)
    x = np.cross(up, z)
    if np.linalg.norm(x) < 1e-9:
        x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, eye
    return m


def camera_pose(cam: Camera, t: float, world) -> np.ndarray:
    """The camera's pose at time t [s] for its mode: fixed, orbit (around look_at) or follow (a butterfly of
    ``world``, a :class:`warpfly.world.World`)."""
    if cam.mode == "fixed":
        return look_at(cam.position_cm, cam.look_at_cm)
    if cam.mode == "orbit":
        a = 2 * math.pi * t / cam.orbit_period_s - math.pi / 2
        c = np.asarray(cam.look_at_cm, dtype=np.float64)
        eye = c + np.array([cam.orbit_radius_cm * math.cos(a), cam.orbit_radius_cm * math.sin(a), 0.0])
        eye[2] = cam.orbit_height_cm
        return look_at(eye, c)
    i = cam.follow_index
    s = world.swarm.state
    p = s.pos[i : i + 1].numpy()[0].astype(np.float64)  # one butterfly, not the whole swarm, per frame
    yaw = float(s.yaw[i : i + 1].numpy()[0])
    back = np.array([-math.cos(yaw), -math.sin(yaw), 0.5])
    eye = p + cam.follow_distance_cm * back / np.linalg.norm(back)
    eye[2] = max(eye[2], 5.0)
    return look_at(eye, p)


def lens(cam: Camera, width: int, height: int, world_size_cm) -> pyrender.PerspectiveCamera:
    """pyrender's perspective camera for ``cam`` at width x height [px]; it sees 1 cm to 4 world diagonals."""
    sx, sy, sz = world_size_cm
    zfar = 4.0 * math.sqrt(sx * sx + sy * sy + sz * sz)
    return pyrender.PerspectiveCamera(yfov=math.radians(cam.fov_deg), znear=ZNEAR_CM, zfar=zfar,
                                      aspectRatio=width / height)


def focal_px(cam: Camera, height: int) -> float:
    """Pixels on screen per unit of size / distance."""
    return 0.5 * height / math.tan(0.5 * math.radians(cam.fov_deg))


def frustum(camera: pyrender.PerspectiveCamera, width: int, height: int, pose: np.ndarray):
    """The view frustum for a camera pose: its six planes (6, 4) (inward normals, world frame: n.x + d >= 0
    inside) and the view-projection matrix (4, 4) (world -> clip), both float32."""
    m = camera.get_projection_matrix(width, height) @ np.linalg.inv(pose)
    planes = np.array([m[3] + m[0], m[3] - m[0], m[3] + m[1], m[3] - m[1], m[3] + m[2], m[3] - m[2]])
    planes /= np.linalg.norm(planes[:, :3], axis=1, keepdims=True)
    return planes.astype(np.float32), m.astype(np.float32)


def linear_depth(window: np.ndarray, znear: float, zfar: float) -> np.ndarray:
    """GL window depth (bottom row first) -> distance along the view axis [cm], 0 where nothing was drawn
    (as pyrender returns it)."""
    d = np.flip(window, axis=0).astype(np.float32)
    empty = d == 1.0
    z = 2.0 * d - 1.0
    out = (2.0 * znear * zfar) / (zfar + znear - z * (zfar - znear))
    out[empty] = 0.0
    return out
