"""The camera: where it is at a time for its mode (fixed, orbit, follow, flyby), its lens, and what it sees (the
view frustum's planes and the view-projection matrix), plus GL's window depth back to distances.

Modes, as a camera operator would move:

- ``fixed`` and ``orbit``: functions of the time.
- ``flyby``: a dolly along a centripetal Catmull-Rom spline through ``path_cm`` (default: a loop through the
  population's area at its mean height), at constant speed (easing in and out at the ends of an open path), the
  camera looking at the path ``look_ahead_cm`` ahead (at ``look_height_cm``); a function of the time.
- ``follow``: a butterfly followed by two critically damped springs, one for the camera's position (behind and
  above the butterfly, along its smoothed direction of flight) and one for the point it looks at (the
  butterfly), with a framing rule (the butterfly stays within ``frame_box`` of the half-width and half-height
  around the centre: the look-at point is pulled towards it when it would leave) and a level horizon (no
  roll). Its state after a frame (:meth:`FollowCamera.state_dict`) is the springs' positions and velocities: a
  function of the butterfly's track up to that frame (:meth:`FollowCamera.replay` recomputes it from a
  trajectory), and checkpointable as it is.
"""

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


MIN_HEIGHT_CM = 5.0  # the camera stays this far above the ground


def camera_pose(cam: Camera, t: float, world, clip_seconds: float = 10.0) -> np.ndarray:
    """The camera's pose at time t [s] for its mode: fixed, orbit (around look_at), flyby (along its path, which a
    clip of ``clip_seconds`` travels by default) or follow (a butterfly of ``world``, a
    :class:`warpfly.world.World`: where the springs would rest, without their lag)."""
    if cam.mode == "fixed":
        return look_at(cam.position_cm, cam.look_at_cm)
    if cam.mode == "orbit":
        a = 2 * math.pi * t / cam.orbit_period_s - math.pi / 2
        c = np.asarray(cam.look_at_cm, dtype=np.float64)
        eye = c + np.array([cam.orbit_radius_cm * math.cos(a), cam.orbit_radius_cm * math.sin(a), 0.0])
        eye[2] = cam.orbit_height_cm
        return look_at(eye, c)
    if cam.mode == "flyby":
        return Flyby(cam, world.scene, clip_seconds).pose(t)
    eye, target = FollowCamera(cam).rest(*subject(world, cam.follow_index))
    return look_at(eye, target)


def make_camera(cam: Camera, world, clip_seconds: float = 10.0):
    """A camera object for a renderer: ``.pose(world)`` gives the pose for the world's current state (a follow
    camera advances its springs to the world's time)."""
    if cam.mode == "follow":
        return FollowCamera(cam)
    if cam.mode == "flyby":
        return _Timed(Flyby(cam, world.scene, clip_seconds).pose)
    return _Timed(lambda t: camera_pose(cam, t, world))


class _Timed:
    """A camera that is a function of the time."""

    def __init__(self, at):
        self.at = at

    def pose(self, world) -> np.ndarray:
        return self.at(world.time)


def subject(world, i: int):
    """Butterfly i's position, velocity [cm, cm/s] and heading [rad] (one butterfly read, not the swarm)."""
    s = world.swarm.state
    return (s.pos[i : i + 1].numpy()[0].astype(np.float64), s.vel[i : i + 1].numpy()[0].astype(np.float64),
            float(s.yaw[i : i + 1].numpy()[0]))


def spring(x: np.ndarray, v: np.ndarray, target: np.ndarray, lag: float, dt: float):
    """A critically damped spring of time constant ``lag`` [s] towards ``target`` after ``dt`` [s] (exact for a
    target at rest over the step): (position, velocity)."""
    w = 1.0 / lag
    d = x - target
    e = math.exp(-w * dt)
    k = (v + w * d) * dt
    return target + (d + k) * e, (v - w * k) * e


class FollowCamera:
    """The follow camera (see the module's docstring). :meth:`pose` advances it to the world's time; its state
    is :meth:`state_dict` (None before the first frame)."""

    def __init__(self, cam: Camera):
        self.cam = cam
        self.state: dict | None = None

    def rest(self, p: np.ndarray, v: np.ndarray, yaw: float) -> tuple[np.ndarray, np.ndarray]:
        """Where the springs pull: the camera behind the butterfly at ``p`` along its direction of flight (its
        heading when it hovers) and above it; the look-at point on it."""
        c = self.cam
        h = v[:2]
        n = float(np.hypot(*h))
        h = h / n if n > 20.0 else np.array([math.cos(yaw), math.sin(yaw)])
        eye = p + np.array([-h[0] * c.follow_distance_cm, -h[1] * c.follow_distance_cm, c.follow_height_cm])
        eye[2] = max(eye[2], MIN_HEIGHT_CM)
        return eye, p.copy()

    def step(self, t: float, p: np.ndarray, v: np.ndarray, yaw: float) -> np.ndarray:
        """The pose at time ``t`` [s] with the butterfly at ``p`` (velocity ``v``, heading ``yaw``)."""
        eye_rest, look_rest = self.rest(p, v, yaw)
        st = self.state
        if st is None:
            st = self.state = {"t": t, "eye": eye_rest, "eye_v": np.zeros(3), "look": look_rest, "look_v": np.zeros(3)}
        elif t > st["t"]:
            dt = t - st["t"]
            st["eye"], st["eye_v"] = spring(st["eye"], st["eye_v"], eye_rest, self.cam.follow_lag_s, dt)
            st["look"], st["look_v"] = spring(st["look"], st["look_v"], look_rest, self.cam.look_lag_s, dt)
            st["eye"][2] = max(st["eye"][2], MIN_HEIGHT_CM)
            st["look"] = self.framed(st["eye"], st["look"], p)
            st["t"] = t
        return look_at(st["eye"], st["look"])

    def framed(self, eye: np.ndarray, look: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The look-at point turned towards the butterfly at ``p`` just enough that it lies within the framing box
        (a cone of the box's smaller half-angle around the view axis)."""
        a, b = look - eye, p - eye
        la, lb = np.linalg.norm(a), np.linalg.norm(b)
        if la < 1e-6 or lb < 1e-6:
            return look
        a, b = a / la, b / lb
        limit = math.atan(self.cam.frame_box * math.tan(0.5 * math.radians(self.cam.fov_deg)))
        angle = math.acos(float(np.clip(a @ b, -1.0, 1.0)))
        if angle <= limit:
            return look
        s = math.sin(angle)  # slerp from the butterfly's direction towards the view axis, to the limit
        d = (math.sin(limit) * a + math.sin(angle - limit) * b) / s  # (limit from the butterfly's direction)
        return eye + d * la

    def pose(self, world) -> np.ndarray:
        return self.step(world.time, *subject(world, self.cam.follow_index))

    def state_dict(self) -> dict | None:
        """The springs after the last frame: time [s], camera and look-at positions [cm] and velocities [cm/s]."""
        return None if self.state is None else {k: (np.array(v) if k != "t" else v) for k, v in self.state.items()}

    def load_state_dict(self, state: dict | None) -> None:
        self.state = None if state is None else {k: (np.array(v, float) if k != "t" else float(v))
                                                 for k, v in state.items()}

    def replay(self, times, positions, velocities, yaws) -> np.ndarray:
        """The poses along a recorded track of the butterfly (per frame: time [s], position, velocity, heading),
        from the state it has (None: the track's start); leaves the state after the last frame."""
        return np.array([self.step(float(t), np.asarray(p, float), np.asarray(v, float), float(y))
                         for t, p, v, y in zip(times, positions, velocities, yaws)])


class Flyby:
    """A dolly along a spline (see the module's docstring): :meth:`pose` at a time.

    Args:
        cam: the camera (``path_cm``, ``path_seconds``, ``look_ahead_cm``, ``look_height_cm``).
        scene: the validated scene (the default path goes through its population's area).
        clip_seconds: the default time to travel the path [s].
    """

    SAMPLES = 2048  # points along the spline for its arc length

    def __init__(self, cam: Camera, scene, clip_seconds: float):
        self.cam = cam
        pts = np.asarray(cam.path_cm, float)
        self.closed = not len(pts)
        if self.closed:
            pts = default_path(scene)
        self.seconds = cam.path_seconds or clip_seconds
        u = np.linspace(0.0, len(pts) if self.closed else len(pts) - 1, self.SAMPLES)
        self.points = catmull_rom(pts, u, self.closed)
        seg = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        self.arc = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = float(self.arc[-1])

    def at(self, s: float) -> np.ndarray:
        """The point at arc length s [cm] (wrapped on a loop; beyond the ends of an open path, along its end
        tangents)."""
        if self.closed:
            s %= self.length
        elif s < 0 or s > self.length:
            k = 0 if s < 0 else -1
            tangent = self.points[1] - self.points[0] if s < 0 else self.points[-1] - self.points[-2]
            over = s if s < 0 else s - self.length
            return self.points[k] + tangent / np.linalg.norm(tangent) * over
        return np.array([np.interp(s, self.arc, self.points[:, j]) for j in range(3)])

    def travelled(self, t: float) -> float:
        """Arc length at time t [s]: constant speed; an open path eases in and out over its first and last tenth."""
        x = t / self.seconds
        if self.closed:
            return self.length * x
        x = min(max(x, 0.0), 1.0)
        e = 0.1  # ease: a quadratic start and stop, constant speed between, continuous velocity
        v = 1.0 / (1.0 - e)
        if x < e:
            y = 0.5 * v * x * x / e
        elif x > 1.0 - e:
            y = 1.0 - 0.5 * v * (1.0 - x) ** 2 / e
        else:
            y = 0.5 * v * e + v * (x - e)
        return self.length * y

    def pose(self, t: float) -> np.ndarray:
        s = self.travelled(t)
        eye = self.at(s)
        target = self.at(s + self.cam.look_ahead_cm)
        target[2] = self.cam.look_height_cm if self.cam.look_height_cm is not None else eye[2]
        eye[2] = max(eye[2], MIN_HEIGHT_CM)
        return look_at(eye, target)


def default_path(scene) -> np.ndarray:
    """A flyby's default loop: an ellipse over half the population's area at the lower third of its heights."""
    sx, sy, _ = scene.world.size_cm
    ax, ay = scene.population.area_cm or [0.8 * sx, 0.8 * sy]
    lo, hi = scene.population.height_cm
    z = lo + (hi - lo) / 3.0
    a = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    return np.column_stack([0.25 * ax * np.cos(a), 0.25 * ay * np.sin(a), np.full(8, z)])


def catmull_rom(p: np.ndarray, u: np.ndarray, closed: bool) -> np.ndarray:
    """Points at parameters ``u`` (k + fraction: between point k and k + 1) of the centripetal Catmull-Rom spline
    through ``p`` (n, 3); an open spline's ends are extended by reflection."""
    n = len(p)
    if closed:
        ext = np.vstack([p[-1], p, p[0], p[1]])
    else:
        ext = np.vstack([2 * p[0] - p[1], p, 2 * p[-1] - p[-2]])
    k = np.clip(np.floor(u).astype(int), 0, (n if closed else n - 1) - 1)
    f = (u - k)[:, None]
    p0, p1, p2, p3 = ext[k], ext[k + 1], ext[k + 2], ext[k + 3]

    def knot(a, b):
        return np.maximum(np.linalg.norm(b - a, axis=1, keepdims=True) ** 0.5, 1e-6)

    t0 = np.zeros_like(f)
    t1 = t0 + knot(p0, p1)
    t2 = t1 + knot(p1, p2)
    t3 = t2 + knot(p2, p3)
    t = t1 + f * (t2 - t1)
    a1 = (t1 - t) / (t1 - t0) * p0 + (t - t0) / (t1 - t0) * p1
    a2 = (t2 - t) / (t2 - t1) * p1 + (t - t1) / (t2 - t1) * p2
    a3 = (t3 - t) / (t3 - t2) * p2 + (t - t2) / (t3 - t2) * p3
    b1 = (t2 - t) / (t2 - t0) * a1 + (t - t0) / (t2 - t0) * a2
    b2 = (t3 - t) / (t3 - t1) * a2 + (t - t1) / (t3 - t1) * a3
    return (t2 - t) / (t2 - t1) * b1 + (t - t1) / (t2 - t1) * b2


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
