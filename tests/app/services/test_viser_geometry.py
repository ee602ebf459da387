"""app.services.viser_scene: the batched geometry builders, on worked examples."""
from __future__ import annotations

import numpy as np

from app.services.viser_scene import EXTENT, P_MIN, bar_mesh, colormap, point_cloud


def test_bar_mesh_one_box_per_probable_cell():
    joint = np.array([[0.5, 0.0], [0.25, 0.25]])
    verts, faces = bar_mesh(np.array([0.0, 1.0]), np.array([0.0, 1.0]), joint)
    assert verts.shape == (3 * 8, 3) and faces.shape == (3 * 12, 3)
    assert faces.max() == len(verts) - 1 and faces.dtype == np.uint32
    tops = verts[:, 2].reshape(3, 8).max(1)
    assert np.allclose(sorted(tops), [EXTENT / 2, EXTENT / 2, EXTENT])       # heights relative to the tallest
    # the tallest bar (p = 0.5) stands over cell (0, 0): x, y centred at (0.5, 0.5) / 2 * EXTENT
    box = verts.reshape(3, 8, 3)[int(np.argmax(tops))]
    assert np.allclose(box[:, :2].mean(0), [EXTENT / 4, EXTENT / 4])
    # every triangle of a box uses its own 8 vertices only
    assert all(len(set((f // 8).tolist())) == 1 for f in faces)


def test_bar_mesh_empty():
    verts, faces = bar_mesh(np.arange(3.0), np.arange(3.0), np.zeros((3, 3)))
    assert verts.shape == (0, 3) and faces.shape == (0, 3)


def test_point_cloud_drops_improbable_atoms():
    atoms = np.array([[0, 0, 0], [10, 10, 10], [5, 0, 10]], dtype=float)
    probs = np.array([0.7, P_MIN / 2, 0.3])
    pts, colours = point_cloud(atoms, probs, [0, 0, 0], [10, 10, 10])
    assert pts.shape == (2, 3) and colours.shape == (2, 3) and colours.dtype == np.uint8
    assert np.allclose(pts[1], [EXTENT / 2, 0, EXTENT])
    assert tuple(colours[0]) == (253, 231, 37)          # the most probable atom gets the top of the map


def test_colormap_ends():
    c = colormap(np.array([0.0, 1.0, 0.5]))
    assert tuple(c[0]) == (68, 1, 84) and tuple(c[1]) == (253, 231, 37) and tuple(c[2]) == (33, 145, 140)
