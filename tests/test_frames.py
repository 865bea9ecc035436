"""Identical frames: the same scene and seed render the same pixels on the CPU, in one process and in two (they
differed in 1-5 pixels by up to 42 levels: pyrender drew the meshes in the iteration order of a set of nodes
hashed by memory address, and where two fragments have the same depth the first drawn wins)."""

import subprocess
import sys

import numpy as np

from warpfly import render
from warpfly.scene import load_scene
from warpfly.world import World

OVER = {"render": {"width": 320, "height": 180}}


def test_two_renderers_draw_the_same_frame():
    world = World(load_scene(None, OVER))
    settings = render.RenderSettings.from_scene(world.loaded.scene)
    frames = []
    for _ in range(2):
        r = render.SceneRenderer(world, settings)
        frames.append(r.draw(color_only=True)[0].copy())
        r.close()
    np.testing.assert_array_equal(frames[0], frames[1])


def test_two_runs_render_the_same_pixels(tmp_path):
    """Two `warpfly render` processes with the same seed: the same PNG frames, pixel for pixel."""
    from PIL import Image

    outs = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        r = subprocess.run([sys.executable, "-m", "warpfly.cli", "render", "--out", str(out), "--frames", "2", "--width",
                            "320", "--height", "180", "-q"], capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr
        outs.append([np.asarray(Image.open(out / f"frame_{i:06d}.png")) for i in range(2)])
    for a, b in zip(*outs):
        np.testing.assert_array_equal(a, b)


def test_draw_order_is_the_order_meshes_were_added():
    """The scene's mesh nodes iterate in insertion order (what makes the draw order reproducible)."""
    world = World(load_scene(None, OVER))
    r = render.SceneRenderer(world, render.RenderSettings.from_scene(world.loaded.scene))
    nodes = list(r.scene.mesh_nodes)
    batches = [b.node for b in r.instances.batches]
    assert nodes[-len(batches):] == batches  # the instanced meshes, as Instances built them, after the scenery
    r.close()
