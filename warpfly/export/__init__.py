"""``warpfly export``: the animated scene as USD (usd-core) for Blender, Omniverse, Houdini or usdview, or one frame
as glTF binary (trimesh) for tools without USD.

USD layout: ``/World`` (the default prim; ``upAxis = Z``, ``metersPerUnit = 0.01``: warpfly's centimetres, time
codes = frame numbers at the scene's fps) holds the ground (with ``[render] terrain`` the renderer's hills, flat over
the flown area), the tree line on them (``/World/TreeLine``) and the obstacles (meshes), the flowers (a static
``PointInstancer`` of heads, leaves and straight stems; stems that lean, ``[render] plant_variation``, as one mesh
``/World/Stems``: an instancer holds no shear), one ``PointInstancer`` per species under ``/World/Swarm`` whose prototypes are the body and
the two wings the renderer draws (high detail; per-vertex colours as ``displayColor``; the wings also with
texture coordinates ``st`` into the species' wing texture), the materials (``/World/Looks``: ``UsdPreviewSurface``
reading ``displayColor``, or for wings the texture's colour and its alpha as a cut-out opacity), the sky
(``/World/Sky``, a dome light over a lat-long image of pyrender's sky) and the sun (``/World/Sun``, a distant
light), and the scene's camera (``UsdGeomCamera``: focal length, apertures, f-stop, focus distance). Each frame's
instance positions and orientations come from the renderer's pose function (kernels/poses.py
``butterfly_matrices``, through kernels/export.py; a perched butterfly on its flower's head, kernels/perch.py),
so wings flap and butterflies perch as rendered; orientations are ``quath`` (half
floats: every USD reader takes them), positions exact. warpfly.export.look holds the look's parts.

Files: the root layer ``NAME`` and a folder ``NAME.frames.ID`` beside it (8 hex digits, with warpfly's marker
file) holding the images (``textures/``) and, for a long or large clip, the clip layers. A USD layer keeps all
its time samples in memory until saved, so such a clip is written as value clips: every ``clip_frames`` frames
(about ``CLIP_BYTES`` of samples) go to a layer of their own (``NAME.frames.ID/clip_NNNN.usdc``), saved and
released, and the root layer lists them (``clips`` metadata on ``/World``, with a manifest). Memory then holds
one clip, whatever the clip length; a clip that fits in one such layer is written into the root layer. The root
appears under its name only when everything is written (its frames folder is moved in first under its new name;
an older export's folder is removed after).
"""
from .glb import export_glb
from .parts import InstancePoses, butterfly_meshes, decompose, static_parts  # noqa: F401 (outside the fence)
from .usd import (APERTURE_MM, CLIP_BYTES, FRAMES_MARKER, export_usd, frame_bytes, is_frames_folder,  # noqa: F401
                  require_usd)

# the public API: what docs/api.md and the package's own modules take from here
__all__ = ["APERTURE_MM", "CLIP_BYTES", "export_glb", "export_usd", "frame_bytes", "is_frames_folder", "require_usd"]
