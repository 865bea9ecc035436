"""A warpfly USD stage (warpfly.export) made into a Blender scene ready to render: imported by Blender's USD
importer (the swarm's instancers as instanced point clouds reading the stage's time samples, so the renderer's
motion blur interpolates between them), then the scene's frame rate, frame size and camera lens as pyrender's
(the vertical field of view over the frame's height), the world lit by the stage's sky image, the sun, materials
that let light through the wings and the plants, motion blur over the scene's shutter (ending at the frame, as
pyrender's sub-frame poses), depth of field, pyrender's distance haze (by the compositor), the denoiser and the
render device.

Light: the sky image holds the radiance pyrender's sky shows (warpfly.export.look), the sun's strength is the
scene's ``sun_intensity`` times ``SUN_W_PER_UNIT``; the Khronos PBR Neutral view transform maps the result to the
frame."""

from __future__ import annotations

import math
from pathlib import Path

from ..errors import ConfigError
from ..export import APERTURE_MM
from ..export import look as xl
from ..render import look as lk
from . import ENGINES

SUN_W_PER_UNIT = math.pi  # Blender's sun strength [W/m^2] per unit of the scene's sun_intensity
WING_TRANSLUCENCY = 0.4  # share of a wing's light that passes through it (a Translucent BSDF)
PLANT_TRANSLUCENCY = 0.25  # petals, leaves and stems
VIEW_TRANSFORM = "Khronos PBR Neutral"  # keeps the colours' hue and saturation (AgX greys the sky)
CM_PER_M = 100.0
HAZE_SKY_DEPTH = 1.0e8  # a depth at least this [cm] is the sky (Blender's background: 1e10)
GPU_TYPES = ("OPTIX", "CUDA")  # Cycles' GPU back-ends for --device cuda, first that has a device


def gpu_devices(bpy) -> tuple[str | None, list[str]]:
    """The first of GPU_TYPES that has a device, with its devices' names enabled for Cycles (None, [] if none)."""
    prefs = bpy.context.preferences.addons["cycles"].preferences
    for kind in GPU_TYPES:
        try:
            prefs.compute_device_type = kind
        except TypeError:  # a back-end this build lacks
            continue
        prefs.refresh_devices()
        devs = [d for d in prefs.devices if d.type == kind]
        if devs:
            for d in prefs.devices:
                d.use = d.type == kind
            return kind, [d.name for d in devs]
    return None, []


def check_gpu(bpy, engine: str) -> tuple[str | None, list[str]]:
    """For ``--device cuda``: Cycles' GPU back-end and devices, or one line saying there is none (EEVEE draws on
    the GPU Blender's GL context has, whatever the device)."""
    if engine != "cycles":
        return None, []
    kind, names = gpu_devices(bpy)
    if kind is None:
        raise ConfigError("--device cuda: Cycles finds no CUDA or OptiX GPU on this machine; use --device cpu")
    return kind, names


def set_fps(scene, fps: float) -> None:
    """Blender's frame rate is an integer over a base: a whole rate as it is, else in thousandths."""
    if float(fps).is_integer():
        scene.render.fps, scene.render.fps_base = int(fps), 1.0
    else:
        scene.render.fps, scene.render.fps_base = int(round(fps * 1000)), 1000.0


def _node(nt, kind: str, **inputs):
    n = nt.nodes.new(kind)
    for k, v in inputs.items():
        n.inputs[k].default_value = v
    return n


def translucent(mat, colour_socket, share: float, cutout_socket=None, roughness: float = 0.6) -> None:
    """The material's surface: a Principled BSDF of ``colour_socket``'s colour mixed with a Translucent BSDF of it
    (``share`` of the light through), cut out (a Transparent BSDF) where ``cutout_socket`` is under the threshold."""
    nt = mat.node_tree
    out = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    for n in [n for n in nt.nodes if n.bl_idname in ("ShaderNodeBsdfPrincipled", "ShaderNodeMath")]:
        nt.nodes.remove(n)
    princ = _node(nt, "ShaderNodeBsdfPrincipled", Roughness=roughness)
    trans = nt.nodes.new("ShaderNodeBsdfTranslucent")
    nt.links.new(colour_socket, princ.inputs["Base Color"])
    nt.links.new(colour_socket, trans.inputs["Color"])
    mix = _node(nt, "ShaderNodeMixShader", Fac=share)
    nt.links.new(princ.outputs[0], mix.inputs[1])
    nt.links.new(trans.outputs[0], mix.inputs[2])
    surface = mix.outputs[0]
    if cutout_socket is not None:
        cut = nt.nodes.new("ShaderNodeMath")
        cut.operation = "GREATER_THAN"
        cut.inputs[1].default_value = xl.WING_OPACITY_THRESHOLD
        nt.links.new(cutout_socket, cut.inputs[0])
        hole = nt.nodes.new("ShaderNodeBsdfTransparent")
        both = nt.nodes.new("ShaderNodeMixShader")
        nt.links.new(cut.outputs[0], both.inputs["Fac"])
        nt.links.new(hole.outputs[0], both.inputs[1])
        nt.links.new(surface, both.inputs[2])
        surface = both.outputs[0]
    nt.links.new(surface, out.inputs["Surface"])


def materials(bpy) -> None:
    """Wings (``Wing_*``: their texture's colour, cut out by its alpha) and plants (``Plant``: their vertex colour)
    let light through; the rest keep the importer's Principled BSDF of their vertex colour."""
    for mat in bpy.data.materials:
        nt = mat.node_tree
        if nt is None:
            continue
        mat.surface_render_method = "DITHERED"  # EEVEE: cut-outs by dithering, as opaque surfaces (no sorting)
        if mat.name.startswith("Wing_"):
            tex = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeTexImage")
            tex.extension = "CLIP"
            translucent(mat, tex.outputs["Color"], WING_TRANSLUCENCY, tex.outputs["Alpha"])
        elif mat.name.startswith("Plant"):
            attr = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeAttribute")
            translucent(mat, attr.outputs["Color"], PLANT_TRANSLUCENCY)


def sky_light_share(look: lk.Look) -> float:
    """How much of the sky image's light reaches surfaces: the share that makes an upward-facing surface's
    light from the sky pyrender's (``Look.sky_light_rgb``) where the image, as seen, is brighter (pyrender's sky
    lights at ``sky_light`` times its mean colour)."""
    import numpy as np

    d = xl.latlong_directions(64, 32).reshape(-1, 3)
    up = d[:, 2] > 0
    cos = d[up, 2] * np.sqrt(1.0 - d[up, 2] ** 2)  # cosine-weighted over the texels' solid angles (cos of elevation)
    seen = (xl.sky_radiance(look, d[up]).mean(axis=1) * cos).sum() / cos.sum()
    return float(np.mean(look.sky_light_rgb) / max(seen, 1e-6))


def sky(bpy, scene, image: Path, look: lk.Look) -> None:
    """The world: the stage's sky image (linear radiance / SKY_SCALE) at strength SKY_SCALE as the camera sees it,
    lighting the scene at :func:`sky_light_share` of that."""
    w = bpy.data.worlds.new("Sky")
    scene.world = w
    if w.node_tree is None:  # (Blender 5 makes a world's nodes with it)
        w.use_nodes = True
    nt = w.node_tree
    env = nt.nodes.new("ShaderNodeTexEnvironment")
    env.image = bpy.data.images.load(str(image))
    env.image.colorspace_settings.name = "Non-Color"  # linear values, as the stage's dome reads them
    bg = nt.nodes["Background"]
    nt.links.new(env.outputs["Color"], bg.inputs["Color"])
    path = nt.nodes.new("ShaderNodeLightPath")
    strength = nt.nodes.new("ShaderNodeMix")
    strength.data_type = "FLOAT"
    strength.inputs["A"].default_value = xl.SKY_SCALE * sky_light_share(look)
    strength.inputs["B"].default_value = xl.SKY_SCALE
    nt.links.new(path.outputs["Is Camera Ray"], strength.inputs["Factor"])
    nt.links.new(strength.outputs["Result"], bg.inputs["Strength"])


def sun(bpy, scene, look: lk.Look) -> None:
    """The sun: a sun lamp shining along -sun_dir at the scene's strength, colour and angular size, in place of the
    stage's distant light as imported (which lights nothing in Cycles 5.0.1's render, though its transform and
    settings read back as a new lamp's)."""
    import mathutils

    for o in [o for o in scene.objects if o.type == "LIGHT"]:
        bpy.data.objects.remove(o)
    data = bpy.data.lights.new("Sun", "SUN")
    lamp = bpy.data.objects.new("Sun", data)
    scene.collection.objects.link(lamp)
    lamp.rotation_mode = "QUATERNION"
    lamp.rotation_quaternion = mathutils.Vector(look.sun_dir).to_track_quat("Z", "Y")
    data.energy = look.sun_intensity * SUN_W_PER_UNIT
    data.color = tuple(float(c) for c in lk.linear(look.sun_color))
    data.angle = math.radians(xl.SUN_ANGLE_DEG)


def haze(bpy, scene, look: lk.Look) -> None:
    """pyrender's distance haze, by the compositor: each pixel mixed towards the sky's horizon radiance (what
    pyrender's haze reaches near the horizon) by 1 - exp(-depth / haze_distance_cm); the sky itself untouched."""
    scene.view_layers[0].use_pass_z = True
    ng = bpy.data.node_groups.new("Haze", "CompositorNodeTree")
    ng.interface.new_socket(name="Image", in_out="OUTPUT", socket_type="NodeSocketColor")
    layers = ng.nodes.new("CompositorNodeRLayers")
    layers.scene = scene

    def op(kind: str, a, b):
        n = ng.nodes.new("ShaderNodeMath")
        n.operation = kind
        for sock, v in zip(n.inputs, (a, b)):
            if isinstance(v, float):
                sock.default_value = v
            else:
                ng.links.new(v, sock)
        return n.outputs[0]

    depth = layers.outputs["Depth"]
    seen = op("SUBTRACT", 1.0, op("EXPONENT", op("MULTIPLY", depth, -1.0 / look.haze_distance_cm), 0.0))
    share = op("MULTIPLY", seen, op("LESS_THAN", depth, HAZE_SKY_DEPTH))
    mix = ng.nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    ng.links.new(share, mix.inputs["Factor"])
    ng.links.new(layers.outputs["Image"], mix.inputs[6])  # (A, colour)
    mix.inputs[7].default_value = (*(float(c) for c in lk.unencode(look.sky_horizon)), 1.0)  # (B, colour)
    ng.links.new(mix.outputs[2], ng.nodes.new("NodeGroupOutput").inputs[0])
    scene.compositing_node_group = ng
    scene.render.use_compositing = True


def build(bpy, stage: Path, loaded, *, engine: str, samples: int, width: int, height: int, frames: tuple[int, int],
          gpu: str | None = None, f_stop: float = 0.0, denoise: bool = True):
    """Blender's scene of ``stage`` (a warpfly export of ``loaded``) for ``engine`` (cycles, eevee) at width x
    height, ``samples`` per pixel, frames (first, last); ``gpu``: Cycles' GPU back-end (check_gpu) or None for the
    CPU. Returns the scene. (The importer and Cycles print their progress: the caller keeps it quiet.)"""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    # in the stage's centimetres (no scale on its root: a sun or camera under a scaled parent is lit or focused
    # at that scale in Cycles); the world is this module's own (sky), not one made from the dome light
    bpy.ops.wm.usd_import(filepath=str(stage), apply_unit_conversion_scale=False, create_world_material=False)
    if gpu:
        gpu_devices(bpy)  # (the factory settings reset the preferences' devices)
    scene = bpy.context.scene
    sc = loaded.scene
    look = lk.Look.from_world(sc.world)
    set_fps(scene, sc.render.fps)
    scene.frame_start, scene.frame_end = frames
    r = scene.render
    r.engine = ENGINES[engine]
    r.resolution_x, r.resolution_y, r.resolution_percentage = width, height, 100
    r.pixel_aspect_x = r.pixel_aspect_y = 1.0
    r.image_settings.file_format = "PNG"
    r.image_settings.color_mode = "RGB"
    r.image_settings.color_depth = "8"
    r.film_transparent = False
    r.use_persistent_data = True  # one scene sync for the clip: later frames update only what moved
    scene.view_settings.view_transform = VIEW_TRANSFORM
    cam = scene.objects["Camera"]
    scene.camera = cam
    cam.data.sensor_fit = "VERTICAL"  # pyrender's field of view is the vertical one
    cam.data.sensor_height = APERTURE_MM
    cam.data.lens = APERTURE_MM / (2.0 * math.tan(math.radians(sc.camera.fov_deg) / 2.0))
    cam.data.dof.use_dof = f_stop > 0
    if f_stop > 0:  # (Blender sizes the aperture from the lens's millimetres as metres; the units here are cm)
        cam.data.dof.aperture_fstop = f_stop / CM_PER_M
    materials(bpy)
    sky(bpy, scene, stage.parent / _frames_folder(stage) / xl.TEXTURES / "sky.png", look)
    sun(bpy, scene, look)
    haze(bpy, scene, look)
    shutter = sc.render.shutter_deg / 360.0
    r.use_motion_blur = shutter > 0
    if shutter > 0:
        r.motion_blur_shutter = shutter
        r.motion_blur_position = "END"  # the exposure ends at the frame's time, as pyrender's sub-frame poses
    if engine == "cycles":
        c = scene.cycles
        c.samples = max(1, samples)
        c.use_adaptive_sampling = samples > 16
        c.use_denoising = denoise
        c.denoiser = "OPENIMAGEDENOISE"
        c.device = "GPU" if gpu else "CPU"
        c.max_bounces, c.transparent_max_bounces = 6, 16
    else:
        scene.eevee.taa_render_samples = max(1, samples)
    return scene


def focus_track(stage: Path) -> dict[int, float] | None:
    """The camera's focus distance per frame where the stage animates it (a follow camera) [cm], else None (the
    importer's single value stands)."""
    from pxr import Usd, UsdGeom

    attr = UsdGeom.Camera(Usd.Stage.Open(str(stage)).GetPrimAtPath("/World/Camera")).GetFocusDistanceAttr()
    times = attr.GetTimeSamples()
    return {int(round(t)): float(attr.Get(t)) for t in times} if times else None


def _frames_folder(stage: Path) -> str:
    """The stage's frames folder (warpfly.export writes exactly one beside its root layer)."""
    from ..export import is_frames_folder

    found = [p.name for p in stage.parent.glob(f"{stage.name}.frames.*") if is_frames_folder(p, stage)]
    if len(found) != 1:
        raise ConfigError(f"{stage}: expected one frames folder beside it, found {len(found)}")
    return found[0]
