"""Where a 1080p frame's time goes on the GPU: the draw by part and far level, the splatted frame's read-back,
the pose upload's stages, the next frame simulated behind the drawing.

    python benchmarks/gpu_probe_render.py [render] [readback] [poses] [overlap]

Run on the GPU machine (benchmarks/gpu.sh probe, probe-render, quick, poses, overlap). Prints short tables;
nothing here is used by warpfly itself. Steps:

- ``render``: rendering at 1e5 (bench scene, 1080p): draw time with everything, butterflies only, flowers only,
  ground only, for each far level; the read-back, splat and pose-upload times.
- ``readback``: the splatted frame's read-back, stage by stage.
- ``poses``: the pose upload's stages at POSES_N (default 1e6).
- ``overlap``: the frame loop in sequence against overlapped at OVERLAP_N (default 1e6).
"""

import os
import sys
from pathlib import Path

import numpy as np
import warp as wp

sys.path.insert(0, str(Path(__file__).resolve().parent))
from gpu_probe import dev, timed  # noqa: E402  (the device, warpfly made quiet)

from warpfly.bench import bench_scene  # noqa: E402


def render(n=100_000):
    from warpfly.render import RenderSettings, SceneRenderer
    from warpfly.world import World

    loaded = bench_scene(n)
    world = World(loaded, device=dev, fps=60)
    print(f"{'far level':10s} {'what':18s} {'draw ms':>8s} {'readback ms':>11s} {'splat ms':>9s} {'poses ms':>9s}")
    for far in ("splat", "merged", "instanced"):
        r = SceneRenderer(world, RenderSettings.from_scene(loaded.scene, width=1920, height=1080, far=far))
        r.draw(color_only=True)
        r.draw(color_only=True)
        if far == "splat":
            print("splat read-back:", r.paths()["frame_readback"])
        if far == "merged":
            print(r.paths(), "| detail:", r.settings.detail, "| drawn:", r.drawn())
        bnodes = r.butterfly_nodes()
        fnodes = r.flower_nodes
        groups = {"all": (True, True), "butterflies only": (True, False), "flowers only": (False, True),
                  "ground only": (False, False)}
        poses = 1000 * timed(r.upload_poses, 5)
        for label, (b, f) in (groups.items() if far != "splat" else [("all", (True, True))]):
            for node in bnodes:
                node.mesh.is_visible = b
            for node in fnodes:
                node.mesh.is_visible = f
            rb0, sp0 = r.readback_s, r.splat_s
            t = timed(lambda: r.draw(upload=False, color_only=True), 5)
            rb, sp = (r.readback_s - rb0) / 6, (r.splat_s - sp0) / 6
            print(f"{far:10s} {label:18s} {1000 * (t - rb - sp):8.1f} {1000 * rb:11.2f} {1000 * sp:9.2f} {poses:9.2f}")
        for node in bnodes + fnodes:
            node.mesh.is_visible = True
        r.close()

def readback(n=100_000, w=1920, h=1080):
    """Where the splatted frame's read-back time goes (1e5, 1080p): resolve, colour and depth reads into the
    pixel buffers (RGB, RGBA), map, splat, copy to the host, flip."""
    import time

    from OpenGL import GL

    from warpfly.render import RenderSettings, SceneRenderer
    from warpfly.world import World

    loaded = bench_scene(n)
    world = World(loaded, device=dev, fps=60)
    r = SceneRenderer(world, RenderSettings.from_scene(loaded.scene, width=w, height=h, far="splat"))
    r.draw(color_only=True)
    fr = r.splat.frame()
    rows = []

    def step(label, fn, reps=10):
        GL.glFinish()
        wp.synchronize_device(dev)
        t0 = time.perf_counter()
        for _ in range(reps):
            fn()
        GL.glFinish()
        wp.synchronize_device(dev)
        rows.append((label, 1000 * (time.perf_counter() - t0) / reps))

    step("resolve colour", lambda: r.gl.blit(depth=False))
    step("resolve colour + depth", lambda: r.gl.blit(depth=True))

    def read(fmt, typ, buf):
        GL.glBindBuffer(GL.GL_PIXEL_PACK_BUFFER, buf)
        GL.glReadPixels(0, 0, w, h, fmt, typ, 0)
        GL.glBindBuffer(GL.GL_PIXEL_PACK_BUFFER, 0)

    GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
    step("read RGB -> PBO", lambda: read(GL.GL_RGB, GL.GL_UNSIGNED_BYTE, fr.pbo[0]))
    step("read DEPTH float -> PBO", lambda: read(GL.GL_DEPTH_COMPONENT, GL.GL_FLOAT, fr.pbo[1]))
    step("read RGBA -> PBO (depth's)", lambda: read(GL.GL_RGBA, GL.GL_UNSIGNED_BYTE, fr.pbo[1]))
    step("read DEPTH uint -> PBO", lambda: read(GL.GL_DEPTH_COMPONENT, GL.GL_UNSIGNED_INT, fr.pbo[1]))

    def mapping():
        for g in fr.pbo_gl:
            g.map(dtype=wp.uint8, shape=(h * w * 3,))
        for g in fr.pbo_gl:
            g.unmap()
    step("map + unmap both", mapping)
    step("copy frame to host", lambda: wp.copy(fr.host_color, fr.color))
    step("flip + copy on host", lambda: np.flip(fr.host_color.numpy(), axis=0).copy())
    rb0, sp0 = r.readback_s, r.splat_s
    step("whole draw", lambda: r.draw(color_only=True))
    print(f"read-back {1000 * (r.readback_s - rb0) / 10:.2f} ms, splat {1000 * (r.splat_s - sp0) / 10:.2f} ms per draw")
    for label, ms in rows:
        print(f"{label:28s} {ms:8.2f} ms")
    r.close()

def poses(n=None, w=1920, h=1080, frames=20):
    """Where the pose upload's time goes at N = POSES_N (default 1e6; bench scene, 1080p): the counting launch,
    the counts' read-back, mapping the GL buffers, the writing launch, unmapping [ms per frame], each stage
    timed between a glFinish and a device synchronisation (so their sum exceeds the upload's own time)."""
    import collections
    import time

    from OpenGL import GL

    from warpfly.render import RenderSettings, SceneRenderer
    from warpfly.world import World

    n = n or int(os.environ.get("POSES_N", "1000000"))
    loaded = bench_scene(n)
    world = World(loaded, device=dev, fps=60, fast_math=True)
    r = SceneRenderer(world, RenderSettings.from_scene(loaded.scene, width=w, height=h))
    r.draw(color_only=True)
    acc = collections.defaultdict(float)

    def sync():
        GL.glFinish()
        wp.synchronize_device(dev)

    def timing(label, fn):
        def wrapped(*a, **k):
            sync()
            t0 = time.perf_counter()
            out = fn(*a, **k)
            sync()
            acc[label(*a, **k) if callable(label) else label] += time.perf_counter() - t0
            return out
        return wrapped

    up = r.poses
    cull, counts = up._cull, up._counts
    up._cull = timing(lambda *a, count_only=False, **k: "cull: count" if count_only else "cull: write", cull)
    up._counts = timing("counts to host", counts)
    reg = wp.RegisteredGLBuffer
    saved = reg.map, reg.unmap
    reg.map, reg.unmap = timing("map", reg.map), timing("unmap", reg.unmap)
    try:
        whole = 0.0
        for _ in range(frames):
            world.step_frame()
            sync()
            t0 = time.perf_counter()
            r.upload_poses()
            sync()
            whole += time.perf_counter() - t0
    finally:
        reg.map, reg.unmap = saved
    print(f"pose upload at N={n}, {w}x{h}: {1000 * whole / frames:.2f} ms per frame (stages synchronised); drawn {r.drawn()}")
    for label, t in sorted(acc.items(), key=lambda x: -x[1]):
        print(f"  {label:18s} {1000 * t / frames:8.2f} ms")
    r.close()

def overlap(n=None, w=1920, h=1080, frames=60):
    """The frame loop in sequence against the next frame simulated behind this frame's drawing (N = OVERLAP_N,
    default 1e6; bench scene, OVERLAP_SIZE 1920x1080, OVERLAP_FRAMES 60; the frames dropped instead of encoded): frames/s and the stages of
    warpfly.render.RenderTimes (``frame`` and ``overlapped``, alternating twice), and the drawing alone and the
    simulation alone."""
    import time

    from warpfly.render import RenderSettings, RenderTimes, SceneRenderer
    from warpfly.world import World

    n = n or int(os.environ.get("OVERLAP_N", "1000000"))
    frames = int(os.environ.get("OVERLAP_FRAMES", frames))
    w, h = (int(x) for x in os.environ.get("OVERLAP_SIZE", f"{w}x{h}").split("x"))
    loaded = bench_scene(n)
    world = World(loaded, device=dev, fps=60, fast_math=True)
    world.capture()
    r = SceneRenderer(world, RenderSettings.from_scene(loaded.scene, width=w, height=h))
    r.draw(color_only=True)

    class Drop:
        def write(self, image):
            pass

    sink = Drop()
    rows = []
    for label in ("in sequence", "overlapped", "in sequence", "overlapped", "drawing alone", "simulation alone"):
        times = RenderTimes()
        def one():
            if label == "in sequence":
                times.frame(world, r, sink)
            elif label == "overlapped":
                times.overlapped(world, r, sink)
            elif label == "drawing alone":
                times.frame(world, r, sink, step=False)
            else:
                world.step_frame()
        for _ in range(5):
            one()
        wp.synchronize_device(dev)
        times.__init__()
        t0 = time.perf_counter()
        for _ in range(frames):
            one()
        wp.synchronize_device(dev)
        rows.append((label, (time.perf_counter() - t0) / frames, times.per_frame_ms()))
    print(f"frame at N={n}, {w}x{h} (frames dropped, not encoded), {frames} frames each; ms: sim poses draw splat readback:")
    for label, t, ms in rows:
        split = " ".join(f"{v:.1f}" for k, v in ms.items() if k != "encode")
        print(f"  {label:18s} {1000 * t:7.2f} ms {1 / t:6.1f} fps   {split}")
    r.close()


STEPS = {"render": render, "readback": readback, "poses": poses, "overlap": overlap}
if __name__ == "__main__":
    for step in sys.argv[1:] or ["render"]:
        STEPS[step]()
