"""Named vertex-id polylines on the demo face (lips, brows, lids, cheeks, nose, chin)."""
from __future__ import annotations

import numpy as np


def _grid_curve(points, grid, x_lo, x_hi, target_y):
    """One vertex per front-grid column along the curve ``y = target_y(x)``.

    In each column, the vertex with the least ``|y - target_y(x)|`` (at its
    own x: grid columns lean) is kept if it lies in ``[x_lo, x_hi]``. The
    result runs left to right as a staircase at most one grid row (about
    0.15 cm here) off the curve; smooth it before using it as a stroke.

    Parameters
    ----------
    grid : (columns, rows) vertex ids to choose from
    """
    ids = []
    for column in grid:
        p = points[column]
        best = column[int(np.argmin(np.abs(p[:, 1] - target_y(p[:, 0]))))]
        if x_lo <= points[best, 0] <= x_hi:
            ids.append(best)
    return np.asarray(ids, dtype=np.int64)


def _features(vertices, parts, skin, lids):
    """Named vertex-id polylines (see ``datasets.demo_face_features``)."""
    upper, lower = skin["mouth_upper"], skin["mouth_lower"]
    line_x, line_y = vertices[upper, 0], vertices[upper, 1]
    xc = line_x[-1]
    grid = skin["front"]
    row = skin["mouth_row"]

    def line(x):
        return np.interp(x, line_x, line_y)

    def g(x):
        return np.sqrt(np.clip(1.0 - (x / xc) ** 2, 0.0, 1.0))

    inner = (line_x[0] + 1e-9, line_x[-1] - 1e-9)
    features = {"mouth_upper": upper.copy(), "mouth_lower": lower.copy(),
                "mouth_corner_R": upper[:1].copy(), "mouth_corner_L": upper[-1:].copy()}
    # Lip borders at the heights _lip_fields uses; the upper one from the rows
    # above the mouth line, the lower one from the rows below it.
    top = _grid_curve(vertices, grid[:, row + 1:], *inner,
                      lambda x: line(x) + (0.7 + 0.14 * np.exp(-(((np.abs(x) - 0.5) / 0.35) ** 2))) * g(x))
    bottom = _grid_curve(vertices, grid[:, :row], *inner, lambda x: line(x) - 0.95 * g(x) ** 0.8)
    features["upper_lip"] = np.concatenate([upper[:1], top, upper[-1:]])
    features["lower_lip"] = np.concatenate([upper[:1], bottom, upper[-1:]])
    band = grid[:, row + 1:]
    for side, s in (("L", 1.0), ("R", -1.0)):
        lo, hi = sorted((s * 0.9, s * 5.2))
        features[f"brow_{side}"] = _grid_curve(
            vertices, band, lo, hi,
            lambda x: 4.5 + 0.45 * np.sin(np.pi * np.clip((np.abs(x) - 0.9) / 4.3, 0, 1) * 0.85))
        lo, hi = sorted((s * 1.8, s * 5.0))
        features[f"cheek_{side}"] = _grid_curve(vertices, band, lo, hi, lambda x: 0.7 + 0.12 * (np.abs(x) - 1.8))
        for name in ("upper_lid", "lower_lid"):
            margin = lids[name][4] + parts[f"{name}_{side}"][0]
            features[f"{name}_{side}"] = margin[np.argsort(vertices[margin, 0], kind="stable")]
        features[f"eye_front_{side}"] = np.array([parts[f"eyeball_{side}"][0]], dtype=np.int64)
    mid = grid[grid.shape[0] // 2]
    mid_xyz = vertices[mid]
    tip = mid[np.argmax(np.where(mid_xyz[:, 1] > -1.6, mid_xyz[:, 2], -np.inf))]
    features["nose_tip"] = np.array([tip], dtype=np.int64)
    bridge = mid[(mid_xyz[:, 1] <= 4.0) & (mid_xyz[:, 1] >= vertices[tip, 1])]
    features["nose_bridge"] = bridge[np.argsort(-vertices[bridge, 1], kind="stable")]
    skin_ids = np.arange(*parts["skin"])
    skin_xyz = vertices[skin_ids]
    chin_zone = (np.abs(skin_xyz[:, 0]) < 1e-9) & (skin_xyz[:, 1] < -5.5) & (skin_xyz[:, 1] > -9.5)
    chin = skin_ids[chin_zone][np.argmax(skin_xyz[chin_zone, 2])]
    features["chin"] = np.array([chin], dtype=np.int64)
    return features
