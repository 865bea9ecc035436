"""Issue 30: petals shaded smooth up close: the normals the renderer draws a head with follow the petal's surface."""

import numpy as np

from warpfly.assets import flowers
from warpfly.render.instances import soup


def angles(a, b):
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    return np.degrees(np.arccos(np.clip((a * b).sum(axis=1), -1.0, 1.0)))


def test_a_daisy_petal_is_shaded_with_its_ellipsoid_normals():
    head = flowers.flower_mesh("daisy", flowers.DEFAULT_COLORS["daisy"])
    pos, nrm, _, _ = soup(head)
    r = flowers.FLOWER_GEOMETRY["daisy"].head_radius
    # the first petal (angle 0): an ellipsoid of semi-axes (0.5, 0.16, 0.05) r around (0.55 r, 0, 0); its surface's
    # normal at p is the gradient (p / axes^2), written here from the shape, not from the mesh
    axes = np.array([0.5, 0.16, 0.05]) * r
    q = (pos - [0.55 * r, 0.0, 0.0]) / axes
    on = np.abs(np.linalg.norm(q, axis=1) - 1.0) < 0.02  # the first petal's vertices (the others lie elsewhere)
    on &= np.abs(pos[:, 1]) < 0.2 * r
    assert on.sum() >= 60
    true = (pos[on] - [0.55 * r, 0.0, 0.0]) / axes**2
    drawn = angles(nrm[on], true)
    faceted = angles(np.repeat(head.face_normals, 3, axis=0)[on], true)
    assert np.median(drawn) < 0.5 * np.median(faceted), (np.median(drawn), np.median(faceted))
    assert np.median(drawn) < 12.0
    # continuous across the petal: triangles meeting at a vertex shade it with one normal
    key = np.round(pos[on], 5)
    _, inv = np.unique(key, axis=0, return_inverse=True)
    spread = max(angles(nrm[on][inv == k], np.repeat(nrm[on][inv == k][:1], (inv == k).sum(), axis=0)).max()
                 for k in range(inv.max() + 1))
    assert spread < 1e-3

