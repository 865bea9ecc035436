"""The butterfly and flower meshes' geometry against properties they must have whatever their details: a body is
the same shape at every size (every length a fraction of the wing length), a flat-petalled head is its petals
evenly spaced about its axis, lying in its plane."""

import math

import numpy as np
import pytest

from warpfly.assets.butterflies import body_mesh
from warpfly.assets.flowers import FLOWER_GEOMETRY, flower_mesh
from warpfly.species import PRESETS


@pytest.mark.parametrize("name", ["ageha", "monshiro", "ichimonji_seseri"])
@pytest.mark.parametrize("detail", ["high", "low", "far"])
def test_a_body_scales_with_the_wing_length(name, detail):
    """The body (antennae included) of a species with wings 2.5 times as long is the same mesh 2.5 times as large,
    in the same colours (planted: the antennae set 0.05 / L behind the head instead of 0.05 L -> fails)."""
    sp = PRESETS[name]
    big = sp.model_copy(update={"wing_length_cm": 2.5 * sp.wing_length_cm})
    a, b = body_mesh(sp, name, detail), body_mesh(big, name, detail)
    assert len(a.vertices) > 5
    # (the lathe's two cap points lie 1e-4 cm beyond its ends at every size)
    np.testing.assert_allclose(b.vertices, 2.5 * a.vertices, rtol=0, atol=2e-4)
    np.testing.assert_array_equal(b.visual.vertex_colors, a.visual.vertex_colors)


@pytest.mark.parametrize("kind", [k for k in FLOWER_GEOMETRY if k != "tulip"])
def test_flat_petals_are_evenly_spaced_about_the_heads_axis_in_its_plane(kind):
    """Every vertex outside the head's centre (its petals) lies within 5 % of the head radius of the head's plane,
    and the petals turned by one petal's angle about the axis are the petals again (planted: the petals' turn
    about x + z instead of z -> fails)."""
    g = FLOWER_GEOMETRY[kind]
    v = np.asarray(flower_mesh(kind, (1.0, 0.0, 0.0)).vertices)
    petals = v[np.hypot(v[:, 0], v[:, 1]) > 0.36 * g.head_radius]  # the centre is a sphere of 0.35 head radii
    assert len(petals) >= 3 * g.petals
    assert np.abs(petals[:, 2]).max() <= 0.05 * g.head_radius * (1 + 1e-9)
    a = 2 * math.pi / g.petals
    turned = petals @ np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]]).T
    gap = np.linalg.norm(turned[:, None, :] - petals[None, :, :], axis=2).min(axis=1)
    assert gap.max() < 1e-6 * g.head_radius


def test_a_double_sided_mesh_keeps_its_colours_on_both_sides():
    """warpfly.assets.common.double_sided: colours given as RGB in [0, 1] become bytes (255 c, rounded; the rigid
    vertex tag as alpha), RGBA bytes pass as they are; both windings carry them."""
    from warpfly.assets.common import TAG_RIGID, double_sided

    v = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.0, 1, 0]])
    f = np.array([[0, 1, 2]])
    rgb = np.array([[0.2, 0.5, 1.0], [0.0, 0.25, 0.75], [1.0, 1.0, 0.1]])
    m = double_sided(v, f, rgb)
    want = np.column_stack([np.round(255 * rgb), np.full(3, TAG_RIGID)])
    np.testing.assert_array_equal(np.asarray(m.visual.vertex_colors), np.vstack([want, want]))
    rgba = np.array([[10, 20, 30, 200], [40, 50, 60, 100], [70, 80, 90, 255]])
    np.testing.assert_array_equal(np.asarray(double_sided(v, f, rgba).visual.vertex_colors), np.vstack([rgba, rgba]))
    assert len(m.faces) == 2 and np.allclose(m.face_normals[0], -m.face_normals[1])
