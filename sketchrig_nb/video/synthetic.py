"""Synthetic test video: a rig rendered through known poses, with skin texture optical flow can follow."""
from __future__ import annotations

import numpy as np

from .reading import Video, read_video

__all__ = ["marked_colors", "render_video"]


def marked_colors(vertices, dark_ids=(), radius: float = 0.25, texture: float = 0.15, seed: int = 0,
                  base=(205, 170, 150), dark=(60, 30, 30)) -> np.ndarray:
    """Per-vertex colours (V, 3) uint8 that optical flow can follow.

    Skin of colour ``base`` with a smooth pseudo-random mottling of relative
    amplitude ``texture`` (sums of random plane waves in world space, seeded),
    and dark marks on every vertex within ``radius`` (world units) of the
    vertices ``dark_ids`` (feature lines: lips, brows, lid margins). A flat
    shaded mesh has no texture to track; real faces do.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    rng = np.random.default_rng(seed)
    size = float(np.ptp(vertices, axis=0).max()) or 1.0
    waves = rng.normal(size=(12, 3)) * (2 * np.pi / size) * rng.uniform(4, 16, size=(12, 1))
    phases = rng.uniform(0, 2 * np.pi, 12)
    pattern = np.sin(vertices @ waves.T + phases).mean(axis=1) * np.sqrt(2)
    colors = np.asarray(base, dtype=np.float64)[None] * (1 + texture * pattern[:, None])
    dark_ids = np.asarray(dark_ids, dtype=np.int64)
    if dark_ids.size:
        from scipy.spatial import cKDTree
        near = cKDTree(vertices[dark_ids]).query(vertices, distance_upper_bound=radius)[0] < radius
        colors[near] = dark
    return np.clip(np.round(colors), 0, 255).astype(np.uint8)


def render_video(rig, camera, poses, vertex_colors=None, faces=None, fps: float = 25.0, **snapshot_options) -> Video:
    """Render a rig through poses (F, d) with :func:`~sketchrig_nb.render.snapshot`: a test video.

    ``faces`` may restrict drawing to the triangles that can be seen (a
    front half), which is faster and changes nothing in view. Returns a
    :class:`Video` (frames stored BGR like every Video).
    """
    from ..render import snapshot

    poses = np.atleast_2d(np.asarray(poses, dtype=np.float64))
    faces = rig.faces if faces is None else faces
    frames = [snapshot(rig.deform(x), faces, camera, vertex_colors=vertex_colors, **snapshot_options)
              for x in poses]
    return read_video(np.stack(frames), fps=fps, channel_order="rgb")
