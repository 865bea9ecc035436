"""The before/after frames of docs/rendering.md (docs/img/): the default clip's frame at 5 s (the code before issue
17: its default, the orbit camera; after: the default flyby, and the orbit camera too), 480x270, quantised to a
96-colour palette (a few tens of KB each); (with --species) the close-up of the four species, one pose and
blurred; (with --flight) issue 30's: the default clip's frame at 0.2 s, 720p, its 480x270 around the butterflies
flying nearest (flight-TAG.png), and (after) a Monshiro's beat blurred as before (4 poses) and now (blur.png);
(with --perch-only) a butterfly of each species perched on a flower of each kind (perch-TAG.png); (with
--plants-only) a 480x270 of the default clip's frame 96 at 720p, the flower field (plants-TAG.png); (with --ao-only)
another, the ground around the boulder and the stems (ao-TAG.png); (with --treeline-only) the tree line close up
without and with its trunks (treeline-before.png, treeline-after.png).

    PYTHONPATH=<an older checkout's package> python benchmarks/look_frames.py --tag before   (before.png)
    python benchmarks/look_frames.py --tag after --species                 (after.png, after-orbit.png, species.png)
    PYTHONPATH=<main before issue 30> python benchmarks/look_frames.py --tag before --flight-only  (flight-before.png)
    python benchmarks/look_frames.py --tag after --flight-only             (flight-after.png, blur.png)
    PYTHONPATH=<main before the perches> python benchmarks/look_frames.py --tag before --perch-only (perch-before.png)
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
from PIL import Image

from warpfly.runtime import quiet_warp
from warpfly.scene import load_scene
from warpfly.world import World
from warpfly import render

W, H, T = 480, 270, 5.0


def save(image: np.ndarray, path: Path) -> None:
    Image.fromarray(image).quantize(96, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE).save(path, optimize=True)
    print(path, path.stat().st_size // 1024, "KB")


def frame_at(camera: dict, t: float) -> np.ndarray:
    loaded = load_scene("meadow", {"render": {"width": W, "height": H}, "camera": camera})
    world = World(loaded)
    r = render.SceneRenderer(world, render.RenderSettings.from_scene(loaded.scene))
    while world.time < t - 1e-6:
        world.step_frame()
        if camera.get("mode") == "follow":
            r.camera.pose(world)
    image, _ = r.draw(color_only=True)
    r.close()
    return image


def species_strip() -> np.ndarray:
    """The four species side by side, a little from above, each once unblurred and once with the meadow's shutter."""
    rows = []
    for blur in (False, True):
        over = {"population": {"mix": {"ageha": 1, "monshiro": 1, "ruri_tateha": 1, "ichimonji_seseri": 1}},
                "flowers": {"count": 0}, "behaviour": {"mode": "wander", "obstacles": []},
                "camera": {"mode": "fixed", "position_cm": [0.0, -16.0, 78.0], "look_at_cm": [0.0, 0.0, 41.0],
                           "fov_deg": 42.0},
                "render": {"width": W, "height": 136} | ({} if blur else {"shutter_deg": 0.0})}
        loaded = load_scene("meadow", over)
        world = World(loaded)
        for _ in range(4):
            world.step_frame()
        s = world.swarm.state
        s.pos.assign(np.array([[-15, 0, 42], [-5, 0, 40], [5, 0, 42], [15, 0, 40]], np.float32))
        s.vel.zero_()
        s.yaw.assign(np.full(4, math.radians(90), np.float32))
        r = render.SceneRenderer(world, render.RenderSettings.from_scene(loaded.scene))
        rows.append(r.draw(color_only=True)[0])
        r.close()
    return np.vstack(rows)


FLIGHT_FRAME = 5  # 0.21 s at 24 fps: butterflies flying against the sky, one over the flowers by the boulder
FLIGHT_CROP = (300, 40)  # the 480x270 of the 1280x720 frame around them and the tree (x, y of its top left)


def clip_crop(frame: int, x: int, y: int, **settings) -> np.ndarray:
    """The default clip's ``frame`` (720p), its 480x270 from (x, y); ``settings``: RenderSettings fields."""
    loaded = load_scene("meadow", {})
    world = World(loaded)
    r = render.SceneRenderer(world, render.RenderSettings.from_scene(loaded.scene, **settings))
    for _ in range(frame):
        world.step_frame()
    image, _ = r.draw(color_only=True)
    r.close()
    return image[y:y + H, x:x + W]


def flight_frame() -> np.ndarray:
    return clip_crop(FLIGHT_FRAME, *FLIGHT_CROP)


def blur_pair() -> np.ndarray:
    """A Monshiro 10 cm in front of the camera seen from behind (its wings beat about the view's axis) at the
    meadow's 24 fps and 270 degree shutter: the wings at 4 poses (before issue 30) and now, 160x120 each, x2."""
    over = {"population": {"mix": {"monshiro": 1}}, "flowers": {"count": 0},
            "behaviour": {"mode": "wander", "obstacles": []}, "world": {"grass_tufts_per_m2": 0.0},
            "camera": {"mode": "fixed", "position_cm": [0.0, -10.0, 40.0], "look_at_cm": [0.0, 0.0, 40.0],
                       "fov_deg": 40.0},
            "render": {"width": 160, "height": 120, "shadows": False, "blur_poses": 4}}
    loaded = load_scene("meadow", over)
    world = World(loaded)
    s = world.swarm.state
    for _ in range(4):
        world.step_frame()
        s.pos.assign(np.array([[0.0, 0.0, 40.0]], np.float32))
        s.vel.zero_()
        s.yaw.assign(np.full(1, math.radians(90), np.float32))
    out = []
    for kw in ({"blur_poses_low": 0, "blur_poses_high": 0}, {}):
        r = render.SceneRenderer(world, render.RenderSettings.from_scene(loaded.scene, **kw))
        out.append(r.draw(color_only=True)[0])
        r.close()
    return np.hstack(out).repeat(2, axis=0).repeat(2, axis=1)


PERCHED = (("daisy", "monshiro"), ("tulip", "ruri_tateha"), ("cosmos", "ageha"), ("sunflower", "ichimonji_seseri"))


def perch_frame() -> np.ndarray:
    """Issue 30, a butterfly of each species perched on a flower of each kind (a Ruri-tateha on the red tulip),
    its wings folded as it lands, close up from a little above: 480x270."""
    from warpfly.kernels.types import Mode

    explicit = [{"kind": k, "position_cm": [-27.0 + 18.0 * j, 0.0], "height_cm": 32.0} for j, (k, _) in enumerate(PERCHED)]
    over = {"population": {"mix": {name: 1 for _, name in PERCHED}}, "flowers": {"count": 0, "explicit": explicit},
            "behaviour": {"mode": "wander", "obstacles": []}, "world": {"grass_tufts_per_m2": 0.0},
            "camera": {"mode": "fixed", "position_cm": [0.0, -46.0, 46.0], "look_at_cm": [0.0, 0.0, 34.0],
                       "fov_deg": 44.0},
            "render": {"width": W, "height": H, "shutter_deg": 0.0}}
    loaded = load_scene("meadow", over)
    world = World(loaded)
    names = world.species_names
    sid = world.swarm.species_id_np
    s = world.swarm.state
    pos = np.zeros((world.n, 3), np.float32)
    flap = np.zeros(world.n, np.float32)
    for j, (_, name) in enumerate(PERCHED):  # standing where the simulation stands it: 0.5 cm over the stem's top
        i = int(np.flatnonzero(sid == names.index(name))[0])
        pos[i] = (-27.0 + 18.0 * j, 0.0, 32.5)
        flap[i] = math.radians(world.swarm.species[sid[i]].flap_max_up_deg)
    s.pos.assign(pos)
    s.vel.zero_()
    s.yaw.assign(np.radians([20.0, 160.0, 35.0, 140.0]).astype(np.float32)[:world.n])
    for name, v in (("flap", flap), ("stroke_from", flap), ("stroke_to", flap)):
        getattr(s, name).assign(v)
    for name in ("pitch", "feather", "stroke_freq", "phase"):
        getattr(s, name).zero_()
    s.held.fill_(1)
    s.mode.fill_(int(Mode.PERCHED))
    r = render.SceneRenderer(world, render.RenderSettings.from_scene(loaded.scene))
    image = r.draw(color_only=True)[0]
    r.close()
    return image


PLANTS_FRAME = 96  # 4 s into the default clip: the flower field ahead, the tree and the boulder


AO_CROP = (300, 300)
TERRAIN_CROP = (0, 0)  # the 480x270 of that frame with the horizon behind the tree
GRASS_CROP = (400, 450)  # ... and with the grass nearest the camera (the boulder's foot, the stems' feet nearest)


def plants_frame() -> np.ndarray:
    """The default clip's frame PLANTS_FRAME at 720p, its 480x270 below the horizon (the stems and leaves)."""
    return clip_crop(PLANTS_FRAME, 400, 300)


def treeline_frame(trunks: bool) -> np.ndarray:
    """Issue 30, the tree line from 10 m before one of its round-crowned trees, level with its trunks (with
    assets.terrain.TRUNKS off: crowns floating over the hills, as before; on: on their trunks), 480x270. The world
    is made tall only so that a camera may stand that far out (the land takes the meadow's ground plan)."""
    from warpfly.assets import terrain

    size = (800.0, 800.0, 3000.0)
    x, y, z, tall, _, _ = next(t for t in terrain.tree_line_trees(size, 7) if not t[4])
    towards = -np.array([x, y]) / math.hypot(x, y)
    eye = np.array([x, y]) + 1000.0 * towards
    ez = float(terrain.height(eye[:1], eye[1:], size, 7)[0]) + 0.3 * tall
    over = {"camera": {"mode": "fixed", "position_cm": [eye[0], eye[1], ez], "look_at_cm": [x, y, z + 0.3 * tall],
                       "fov_deg": 50.0}, "render": {"width": W, "height": H},
            "flowers": {"count": 0}, "population": {"mix": {"monshiro": 1}},
            "world": {"grass_tufts_per_m2": 0.0, "size_cm": list(size)}}
    terrain.TRUNKS = trunks
    loaded = load_scene("meadow", over)
    r = render.SceneRenderer(World(loaded), render.RenderSettings.from_scene(loaded.scene))
    image = r.draw(color_only=True)[0]
    r.close()
    terrain.TRUNKS = True
    return image


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tag", required=True)
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "docs" / "img"))
    ap.add_argument("--species", action="store_true")
    ap.add_argument("--species-only", action="store_true", help="only species.png")
    ap.add_argument("--flight", action="store_true")
    ap.add_argument("--flight-only", action="store_true", help="only flight-TAG.png (and after: blur.png)")
    ap.add_argument("--perch-only", action="store_true", help="only perch-TAG.png")
    ap.add_argument("--plants-only", action="store_true", help="only plants-TAG.png")
    ap.add_argument("--ao-only", action="store_true", help="only ao-TAG.png")
    ap.add_argument("--petals-only", action="store_true", help="only petals-before.png and petals-after.png "
                    "(assets.flowers.SMOOTH_PETALS off with PETAL_RIM 0, and as they are)")
    ap.add_argument("--grass-only", action="store_true", help="only grass-before.png and grass-after.png "
                    "(RenderSettings.grass_variation off and on)")
    ap.add_argument("--terrain-only", action="store_true", help="only terrain-before.png and terrain-after.png "
                    "(RenderSettings.terrain off and on)")
    ap.add_argument("--treeline-only", action="store_true", help="only treeline-before.png and treeline-after.png "
                    "(assets.terrain.TRUNKS off and on)")
    a = ap.parse_args()
    quiet_warp()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.treeline_only:
        for tag, on in (("before", False), ("after", True)):
            save(treeline_frame(on), out / f"treeline-{tag}.png")
        return
    if a.terrain_only:  # the switch off (the flat ground to the horizon, as before) and on
        for tag, on in (("before", False), ("after", True)):
            save(clip_crop(PLANTS_FRAME, *TERRAIN_CROP, terrain=on), out / f"terrain-{tag}.png")
        return
    if a.petals_only:  # the heads of icospheres faceted (as before) and of ellipsoids shaded smooth, perched close-up
        from warpfly.assets import flowers

        for tag, smooth, rim in (("before", False, 0), ("after", True, flowers.PETAL_RIM)):
            flowers.SMOOTH_PETALS, flowers.PETAL_RIM = smooth, rim
            flowers.head_top.cache_clear()
            save(perch_frame(), out / f"petals-{tag}.png")
        return
    if a.grass_only:  # the switch off (the scene's tufts per m2, one colour, as before) and on
        for tag, on in (("before", False), ("after", True)):
            save(clip_crop(PLANTS_FRAME, *GRASS_CROP, grass_variation=on), out / f"grass-{tag}.png")
        return
    if a.ao_only:
        save(clip_crop(PLANTS_FRAME, *AO_CROP), out / f"ao-{a.tag}.png")
        return
    if a.plants_only:
        save(plants_frame(), out / f"plants-{a.tag}.png")
        return
    if a.perch_only:
        save(perch_frame(), out / f"perch-{a.tag}.png")
        return
    if a.flight or a.flight_only:
        save(flight_frame(), out / f"flight-{a.tag}.png")
        if a.tag != "before":
            save(blur_pair(), out / "blur.png")
    if a.flight_only:
        return
    if not a.species_only:
        save(frame_at({}, T), out / f"{a.tag}.png")
        if a.tag != "before":
            save(frame_at({"mode": "orbit"}, T), out / f"{a.tag}-orbit.png")
    if a.species or a.species_only:
        save(species_strip(), out / "species.png")


if __name__ == "__main__":
    main()
