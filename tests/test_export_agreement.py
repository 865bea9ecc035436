"""The exports against each other and the renderer: a GLB's wing materials are the USD stage's (read back with
pxr), the stage's sun is the disc the renderer's shader draws; a GLB's summary says what it holds."""

import pytest

pytest.importorskip("pxr")  # (the export extra: usd-core)

import trimesh  # noqa: E402
from pxr import Usd, UsdShade  # noqa: E402
from small_world import small_scene  # noqa: E402

from warpfly import export as ex  # noqa: E402
from warpfly.world import World  # noqa: E402


def test_glb_wings_are_the_usd_wings_material(tmp_path):
    """Each species' wings in the GLB are a dielectric (metallic 0) with the roughness the USD stage's wing
    UsdPreviewSurface has (a viewer of either file shows the same matte wings)."""
    loaded = small_scene(tmp_path)
    ex.export_usd(loaded, tmp_path / "s.usdc", frames=1)
    ex.export_glb(loaded, tmp_path / "f.glb", frame=0)
    stage = Usd.Stage.Open(str(tmp_path / "s.usdc"))
    sc = trimesh.load(tmp_path / "f.glb")
    names = World(loaded).species_names
    assert names
    for name in names:
        mats = [UsdShade.Material(p) for p in stage.Traverse()
                if p.IsA(UsdShade.Material) and p.GetName().lower() == f"wing_{name}".lower()]
        assert len(mats) == 1, name
        surf = UsdShade.Shader(stage.GetPrimAtPath(mats[0].GetPath().AppendChild("PreviewSurface")))
        rough = surf.GetInput("roughness").Get()
        metal = surf.GetInput("metallic").Get() if surf.GetInput("metallic") else 0.0  # (UsdPreviewSurface's default)
        for side in ("left_wing", "right_wing"):
            m = sc.geometry[f"{name}_{side}"].visual.material
            assert m.metallicFactor == pytest.approx(metal), (name, side)
            assert m.roughnessFactor == pytest.approx(rough), (name, side)


def test_a_glb_summary_says_the_one_frame_it_holds(tmp_path):
    """``export_glb`` returns what it wrote: one frame, the frame asked for, every butterfly."""
    loaded = small_scene(tmp_path)
    got = ex.export_glb(loaded, tmp_path / "f.glb", frame=4)
    assert got == {"output": str(tmp_path / "f.glb"), "frames": 1, "start_frame": 4,
                   "butterflies": World(loaded).n}


def test_the_stage_s_sun_is_as_wide_as_the_renderer_s(tmp_path):
    """The stage's distant light spans the angle (a diameter) of the sun disc the renderer's shader draws: twice
    the angle whose cosine the shader gets as the disc's edge (u_glow.w)."""
    import math

    from pxr import UsdLux

    from warpfly.render import RenderSettings

    loaded = small_scene(tmp_path)
    ex.export_usd(loaded, tmp_path / "s.usdc", frames=1)
    stage = Usd.Stage.Open(str(tmp_path / "s.usdc"))
    suns = [UsdLux.DistantLight(p) for p in stage.Traverse() if p.IsA(UsdLux.DistantLight)]
    assert len(suns) == 1
    edge = RenderSettings.from_scene(loaded.scene).look.uniforms(1.0e5)["u_glow"][3]
    assert suns[0].GetAngleAttr().Get() == pytest.approx(2.0 * math.degrees(math.acos(edge)), rel=1e-5)
