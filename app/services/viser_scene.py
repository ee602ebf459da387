"""The 3-D view: one viser scene that follows the selected agent, state and action.

Geometry is batched: a 3-objective distribution is ONE point cloud (atoms with p > 1e-4,
coloured by probability), a 2-objective one is ONE mesh of merged bars. The builders are pure
functions of numpy arrays; `Scene.show` only swaps the handles.
"""
from __future__ import annotations

import threading

import numpy as np

P_MIN = 1e-4          # atoms below this probability are not drawn
EXTENT = 2.0          # the scene's axes are scaled to [0, EXTENT]


def colormap(x: np.ndarray) -> np.ndarray:
    """Viridis-like map of ``x [N]`` in [0, 1] to uint8 RGB ``[N, 3]`` (piecewise linear, 5 stops)."""
    stops = np.array([[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]], dtype=float)
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0) * (len(stops) - 1)
    lo = np.floor(x).astype(int).clip(0, len(stops) - 2)
    frac = (x - lo)[:, None]
    return (stops[lo] * (1 - frac) + stops[lo + 1] * frac).round().astype(np.uint8)


def _scale(values: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return (np.asarray(values, dtype=float) - lo) / max(hi - lo, 1e-12) * EXTENT


def point_cloud(atoms: np.ndarray, probs: np.ndarray, v_min, v_max) -> tuple[np.ndarray, np.ndarray]:
    """Atoms ``[K, 3]`` with probabilities ``[K]`` -> (points float32 [N, 3], colours uint8 [N, 3]), p > P_MIN only."""
    keep = probs > P_MIN
    pts = np.stack([_scale(atoms[keep, j], v_min[j], v_max[j]) for j in range(3)], axis=1).astype(np.float32)
    p = probs[keep]
    colours = colormap(p / p.max() if p.size else p)
    return pts, colours


def bar_mesh(axis_x: np.ndarray, axis_y: np.ndarray, joint: np.ndarray, height: float = EXTENT,
             ) -> tuple[np.ndarray, np.ndarray]:
    """Bars over the grid ``axis_x [n] x axis_y [m]`` with heights ``joint [n, m]`` (p > P_MIN only), merged.

    Returns (vertices float32 [8B, 3], faces uint32 [12B, 3]): one box of 8 corners and 12
    triangles per bar, all in one array.
    """
    ii, jj = np.nonzero(joint > P_MIN)
    if ii.size == 0:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32)
    dx = EXTENT / max(len(axis_x), 1) * 0.8
    dy = EXTENT / max(len(axis_y), 1) * 0.8
    cx = (ii + 0.5) / len(axis_x) * EXTENT
    cy = (jj + 0.5) / len(axis_y) * EXTENT
    h = joint[ii, jj] / joint.max() * height
    corners = np.array([[x, y, z] for z in (0, 1) for y in (-0.5, 0.5) for x in (-0.5, 0.5)])       # [8, 3]
    size = np.stack([np.full_like(cx, dx), np.full_like(cy, dy), h], axis=1)                       # [B, 3]
    base = np.stack([cx, cy, np.zeros_like(cx)], axis=1)
    verts = base[:, None, :] + corners[None, :, :] * size[:, None, :]
    verts[:, :, 2] = corners[None, :, 2] * h[:, None]
    box = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                    [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]])
    faces = box[None, :, :] + 8 * np.arange(ii.size)[:, None, None]
    return verts.reshape(-1, 3).astype(np.float32), faces.reshape(-1, 3).astype(np.uint32)


class Scene:
    """Owns the handles of the one viser scene; ``show`` replaces them (thread-safe)."""

    def __init__(self, server):
        self.server = server
        self._lock = threading.Lock()
        self._handles: list = []

    def _clear(self) -> None:
        for h in self._handles:
            try:
                h.remove()
            except Exception:  # noqa: BLE001 - a handle of a closed server
                pass
        self._handles = []

    def show(self, dist, action: int, title: str) -> int:
        """Draw ``dist.probs[action]`` (a ReturnDistribution); returns the number of scene objects."""
        support = dist.support
        names = list(dist.objective_names)
        scene = self.server.scene
        with self._lock:
            self._clear()
            if support.n_objectives >= 3:
                keep = [0, 1, 2]
                p = support.marginal(dist.probs[action], keep).reshape(-1) if support.n_objectives > 3 else dist.probs[action]
                atoms = np.stack(np.meshgrid(*[support.axis(j) for j in keep], indexing="ij"), -1).reshape(-1, 3)
                pts, colours = point_cloud(atoms, p, support.v_min, support.v_max)
                self._handles.append(scene.add_point_cloud("/distribution/points", pts, colours, point_size=0.05,
                                                           point_shape="circle"))
                axes = keep
            else:
                if support.n_objectives == 2:
                    joint, axis_y = support.marginal(dist.probs[action], [0, 1]), support.axis(1)
                else:                                   # one objective: a row of bars
                    joint, axis_y = dist.probs[action][:, None], np.zeros(1)
                verts, faces = bar_mesh(support.axis(0), axis_y, joint)
                if len(faces):
                    self._handles.append(scene.add_mesh_simple("/distribution/bars", verts, faces, color=(90, 160, 255),
                                                               flat_shading=True))
                axes = [0, 1] if support.n_objectives == 2 else [0]
            self._handles.append(scene.add_frame("/distribution/origin", axes_length=EXTENT * 1.05, axes_radius=0.01))
            for k, j in enumerate(axes):
                pos = [0.0, 0.0, 0.0]
                pos[k] = EXTENT * 1.12
                lo, hi = support.v_min[j], support.v_max[j]
                self._handles.append(scene.add_label(f"/distribution/axis{k}", f"{names[j]} [{lo:g}, {hi:g}]",
                                                     position=tuple(pos)))
            if len(axes) < 3:
                self._handles.append(scene.add_label("/distribution/axis2", "probability",
                                                     position=(0.0, 0.0, EXTENT * 1.12)))
            self._handles.append(scene.add_label("/distribution/title", title, position=(0.0, EXTENT * 1.3, EXTENT)))
            return len(self._handles)
