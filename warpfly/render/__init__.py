"""Offscreen rendering with pyrender: instanced meshes whose instance buffers the Warp kernels rewrite every frame.

One instanced mesh per (species, part, level of detail) and per (flower part, kind, colour, level); never one
node per butterfly. Each frame the kernels of :mod:`warpfly.kernels.poses` cull against the view frustum, pick a
level of detail by projected size and write column-major 4x4 matrices for every visible butterfly at once into
the existing GL instance buffers (CUDA-OpenGL interop on CUDA, ``glBufferSubData`` on the CPU), never by
re-creating meshes. docs/rendering.md walks through a frame.

The modules, one idea each:

- :mod:`.gl`: the one adapter around pyrender's internals and direct GL calls (framebuffers, reads, buffers);
- :mod:`.camera`: camera poses per mode (fixed, orbit, follow on springs, flyby along a spline), the lens, the
  view frustum, depth conversion;
- :mod:`.look`: the sun, sky, haze, grass and wind the shaders (``shaders/``) and the splat share;
- :mod:`.scenery`: sky dome, sun and its shadow map, ground, rocks and trees;
- :mod:`.instances`: batches, families and levels of detail (the GL meshes the instances are drawn with);
- :mod:`.poses`: the per-frame pose upload (culling launches; CUDA-GL interop or host staging);
- :mod:`.splat`: the splatted far level (frame arrays, read-back, compositing);
- :mod:`.settings`: :class:`RenderSettings`, what a renderer is told;
- :mod:`.renderer`: :class:`SceneRenderer`, the facade composing them;
- :mod:`.job`: :func:`render_job` (``warpfly render``), :class:`RenderTimes`, the sidecar and poster,
  :func:`render_preview` (``warpfly render --preview``).
"""

from .gl import ensure_headless_gl  # first: it selects the headless GL platform before pyrender loads

from .camera import camera_pose, linear_depth, look_at  # noqa: F401 (outside the fence)
from .job import RenderTimes, render_job, render_preview  # noqa: F401 (render_preview: outside the fence)
from .renderer import SceneRenderer
from .settings import RenderSettings

# the public API: what docs/api.md and the package's own modules take from here (the other names imported above
# stay reachable for the tests, outside the fence)
__all__ = ["RenderSettings", "RenderTimes", "SceneRenderer", "render_job"]
