"""The look an export carries, as the pyrender path draws it (warpfly.render.look): the wings' textures (colour and
alpha cut-out, per species and side), the sky as a lat-long image for a ``UsdLuxDomeLight``, the sun as a
``UsdLuxDistantLight``, the materials (``UsdPreviewSurface``: textured wings, vertex-coloured bodies, ground and
plants) and the camera's optics (focal length, aperture, f-stop, focus distance).

The sky image holds linear light (the radiance pyrender's sky shows: ``unencode`` of its colours, the sun's glow
added) divided by ``SKY_SCALE``, as a 16-bit PNG; the dome's intensity is ``SKY_SCALE``. Its columns run as
Blender's equirectangular maps do: u = 0.5 - atan2(y, x) / 2 pi (+x in the middle column, +y a quarter in), the
zenith in the top row and the nadir in the bottom one, in the stage's Z-up frame (the dome prim turns USD's Y-up
lat-long, whose -Z is its middle column, into it).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..render import look as lk

SKY_SCALE = 4.0  # the sky image's values are the sky's linear radiance / this (the dome's intensity)
SKY_PX = (512, 256)  # the sky image's size (lat-long: width, height)
SUN_ANGLE_DEG = 2 * lk.SUN_RADIUS_DEG  # the distant light's angular diameter
TEXTURES = "textures"  # the folder beside the layers that holds the images
WING_OPACITY_THRESHOLD = 0.5  # a wing texel below this alpha is cut out


def sky_radiance(look: lk.Look, d: np.ndarray) -> np.ndarray:
    """The sky's linear radiance (n, 3) in directions ``d`` (n, 3) (unit), as shaders/mesh.frag's sky(): the
    horizon-to-zenith gradient and the sun's glow; below the horizon the horizon's colour."""
    up = np.clip(d[:, 2], 0.0, 1.0)[:, None]
    hor, zen = lk.unencode(look.sky_horizon), lk.unencode(look.sky_zenith)
    c = hor + (zen - hor) * np.sqrt(up)
    cs = np.maximum(d @ np.asarray(look.sun_dir), 0.0)[:, None]
    sun = np.asarray(look.sun_color) * look.sun_intensity
    return c + sun * (lk.GLOW_STRENGTH * cs ** lk.GLOW_POWER + 0.25 * lk.GLOW_STRENGTH * cs ** 4)


def latlong_directions(width: int, height: int) -> np.ndarray:
    """Unit directions (height, width, 3) of a lat-long image's texel centres (row 0: the zenith)."""
    u = (np.arange(width) + 0.5) / width
    v = 1.0 - (np.arange(height) + 0.5) / height
    az = (0.5 - u) * 2 * math.pi  # atan2(y, x)
    el = (v - 0.5) * math.pi
    az, el = np.meshgrid(az, el)
    return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)


def sky_image(look: lk.Look, size: tuple[int, int] = SKY_PX) -> np.ndarray:
    """The sky as a lat-long image (height, width, 3) uint16: linear radiance / SKY_SCALE."""
    w, h = size
    d = latlong_directions(w, h).reshape(-1, 3)
    rad = sky_radiance(look, d).reshape(h, w, 3) / SKY_SCALE
    return np.round(np.clip(rad, 0.0, 1.0) * 65535).astype(np.uint16)


def write_png(path: Path, image: np.ndarray) -> None:
    """An RGB(A) uint8 image, or an RGB uint16 one (PIL writes no 16-bit colour: its chunks written here), as a PNG."""
    if image.dtype != np.uint16:
        from PIL import Image

        Image.fromarray(image).save(path, format="PNG")
        return
    import struct
    import zlib

    h, w, _ = image.shape
    rows = np.concatenate([np.zeros((h, 1), np.uint8), image.astype(">u2").view(np.uint8).reshape(h, -1)], axis=1)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    Path(path).write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 16, 2, 0, 0, 0))
                           + chunk(b"IDAT", zlib.compress(rows.tobytes(), 6)) + chunk(b"IEND", b""))


def wing_textures(world) -> dict[str, dict[str, np.ndarray]]:
    """Per species: its left and right wings' textures (H, W, 4) uint8 and texture coordinates (per vertex of the
    mesh warpfly.assets.butterflies.wing_mesh makes at the high level), as the renderer's textured wings."""
    from ..assets import butterflies

    out = {}
    for k, name in enumerate(world.species_names):
        sp = world.swarm.species[k]
        out[name] = {part: butterflies.wings(sp, name, side, "high") for part, side in (("left_wing", 1),
                                                                                         ("right_wing", -1))}
    return out


def preview_surface(stage, path: str, *, texture: str | None = None, roughness: float = 0.8,
                    vertex_colour: bool = True):
    """A UsdPreviewSurface material at ``path``: its diffuse colour from ``texture`` (an asset path; its alpha the
    opacity, cut out below WING_OPACITY_THRESHOLD, read through the ``st`` primvar) or else from the
    ``displayColor`` primvar."""
    from pxr import Sdf, UsdShade

    mat = UsdShade.Material.Define(stage, path)
    surf = UsdShade.Shader.Define(stage, f"{path}/PreviewSurface")
    surf.CreateIdAttr("UsdPreviewSurface")
    surf.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(roughness)
    if texture is not None:
        st = UsdShade.Shader.Define(stage, f"{path}/TexCoord")
        st.CreateIdAttr("UsdPrimvarReader_float2")
        st.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
        st.CreateOutput("result", Sdf.ValueTypeNames.Float2)
        tex = UsdShade.Shader.Define(stage, f"{path}/Texture")
        tex.CreateIdAttr("UsdUVTexture")
        tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(texture)
        tex.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("sRGB")
        tex.CreateInput("wrapS", Sdf.ValueTypeNames.Token).Set("clamp")
        tex.CreateInput("wrapT", Sdf.ValueTypeNames.Token).Set("clamp")
        tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(st.ConnectableAPI(), "result")
        tex.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
        tex.CreateOutput("a", Sdf.ValueTypeNames.Float)
        surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(tex.ConnectableAPI(), "rgb")
        surf.CreateInput("opacity", Sdf.ValueTypeNames.Float).ConnectToSource(tex.ConnectableAPI(), "a")
        surf.CreateInput("opacityThreshold", Sdf.ValueTypeNames.Float).Set(WING_OPACITY_THRESHOLD)
    elif vertex_colour:
        reader = UsdShade.Shader.Define(stage, f"{path}/DisplayColor")
        reader.CreateIdAttr("UsdPrimvarReader_float3")
        reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("displayColor")
        reader.CreateOutput("result", Sdf.ValueTypeNames.Float3)
        surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(reader.ConnectableAPI(), "result")
    mat.CreateSurfaceOutput().ConnectToSource(surf.ConnectableAPI(), "surface")
    return mat


def towards(z: np.ndarray) -> np.ndarray:
    """A rotation (4, 4) whose local +z is the unit vector ``z`` (x level: in the ground plane)."""
    z = np.asarray(z, np.float64) / np.linalg.norm(z)
    x = np.cross([0.0, 0.0, 1.0], z)
    x = np.array([1.0, 0.0, 0.0]) if np.linalg.norm(x) < 1e-9 else x / np.linalg.norm(x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = x, np.cross(z, x), z
    return m


def lights(stage, look: lk.Look, sky_asset: str) -> None:
    """The sky as /World/Sky (a dome light reading ``sky_asset``, turned from USD's Y-up lat-long into Z up) and the
    sun as /World/Sun (a distant light shining along -sun_dir, of the sun's colour and intensity)."""
    from pxr import Gf, Sdf, UsdGeom, UsdLux

    dome = UsdLux.DomeLight.Define(stage, "/World/Sky")
    dome.CreateTextureFileAttr(Sdf.AssetPath(sky_asset))
    dome.CreateTextureFormatAttr(UsdLux.Tokens.latlong)
    dome.CreateIntensityAttr(SKY_SCALE)
    # lat-long's +Y (its zenith) to the stage's +Z, its -Z (its middle column) to the stage's +X
    UsdGeom.Xformable(dome).AddRotateXYZOp().Set(Gf.Vec3f(90.0, 0.0, -90.0))
    sun = UsdLux.DistantLight.Define(stage, "/World/Sun")
    sun.CreateAngleAttr(SUN_ANGLE_DEG)
    sun.CreateColorAttr(Gf.Vec3f(*(float(c) for c in lk.linear(look.sun_color))))
    sun.CreateIntensityAttr(float(look.sun_intensity))
    UsdGeom.Xformable(sun).AddTransformOp().Set(Gf.Matrix4d(towards(look.sun_dir).T.tolist()))


def focus_distance(pose: np.ndarray, target: np.ndarray) -> float:
    """The distance along the camera's view axis (its -z) from the pose to ``target`` [cm] (at least 1 cm)."""
    return max(1.0, float(-(np.asarray(target) - pose[:3, 3]) @ pose[:3, 2]))


def focus_target(cam, world) -> np.ndarray | None:
    """What the camera holds in focus: the followed butterfly, the look-at point, or None for a flyby (the path
    ``look_ahead_cm`` ahead)."""
    if cam.mode == "flyby":
        return None
    if cam.mode == "follow":
        i = min(cam.follow_index, world.n - 1)
        return world.swarm.state.pos[i:i + 1].numpy()[0].astype(np.float64)
    return np.asarray(cam.look_at_cm, np.float64)
