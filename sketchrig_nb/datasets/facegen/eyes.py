"""The demo face's eyes: icosphere eyeballs and eyelids as thick partial spherical shells."""
from __future__ import annotations

import numpy as np

from .fields import EYE_CENTER, EYE_RADIUS, _bump
from .skin import _quads_to_triangles


def _icosphere(level):
    """Unit icosphere with vertex 0 at +z, faces wound outward."""
    z, r = 1.0 / np.sqrt(5.0), 2.0 / np.sqrt(5.0)
    angles = 2.0 * np.pi * np.arange(5) / 5.0
    verts = np.concatenate([
        [[0.0, 0.0, 1.0]],
        np.column_stack([r * np.cos(angles), r * np.sin(angles), np.full(5, z)]),
        np.column_stack([r * np.cos(angles + np.pi / 5), r * np.sin(angles + np.pi / 5), np.full(5, -z)]),
        [[0.0, 0.0, -1.0]],
    ])
    k = np.arange(5)
    up, lo = 1 + k, 6 + k
    up1, lo1 = 1 + (k + 1) % 5, 6 + (k + 1) % 5
    faces = np.concatenate([
        np.column_stack([np.zeros(5, int), up, up1]),
        np.column_stack([up, lo, up1]),
        np.column_stack([up1, lo, lo1]),
        np.column_stack([np.full(5, 11), lo1, lo]),
    ])
    for _ in range(level):
        edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        unique, inverse = np.unique(edges, axis=0, return_inverse=True)
        mids = len(verts) + inverse.reshape(-1, 3)
        mid_points = verts[unique].mean(axis=1)
        verts = np.concatenate([verts, mid_points / np.linalg.norm(mid_points, axis=1, keepdims=True)])
        a, b, c = faces.T
        ab, bc, ca = mids.T
        faces = np.concatenate([np.column_stack(t) for t in
                                ((a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca))])
    # A convex mesh: orient every triangle by its centroid.
    tri = verts[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = np.einsum("ij,ij->i", normal, tri.mean(axis=1)) < 0
    faces[flip] = faces[flip][:, [0, 2, 1]]
    return verts, faces


def _eyeball():
    """Left eyeball: icosphere with a slight cornea dome; vertex 0 is the front pole."""
    unit, faces = _icosphere(3)
    angle = np.degrees(np.arccos(np.clip(unit[:, 2], -1.0, 1.0)))
    radius = EYE_RADIUS * (1.0 + 0.035 * (1.0 - np.minimum(angle / 32.0, 1.0) ** 2) ** 2
                           - 0.012 * _bump(angle, 0.0, 33.0, 0.0, 5.0, 1.0))
    return EYE_CENTER + unit * radius[:, None], faces


ALPHA_CORNER = np.radians(62.0)   # horizontal half-angle of the eye opening
GAMMA_FAR = np.radians(105.0)     # lids reach this far from the front pole


def _opening(alpha):
    """1 at the middle of the eye opening, 0 at and beyond its corners."""
    return np.clip(1.0 - (alpha / ALPHA_CORNER) ** 2, 0.0, 1.0)


def _margins(alpha):
    """Upper and lower margin elevations (rad) of the opening at horizontal angle alpha.

    ``alpha`` > 0 is lateral (towards the ear). Elevation is the rotation
    about the eye's x axis, the axis of a blink.
    """
    f = _opening(alpha)
    corner = np.radians(1.5) + np.radians(1.5) * alpha / ALPHA_CORNER
    upper = corner + (np.radians(22.0) - corner) * f ** 0.75
    lower = corner - (np.radians(20.0) + corner) * f ** 0.9
    return upper, lower


def _lid(upper, r_in, r_out, columns=33, sheet_rows=9, rim_rows=6):
    """One eyelid of the left eye: a thick spherical shell around EYE_CENTER.

    Columns run along the margin (medial to lateral corner); each column is a
    great-circle arc from the margin away from the eye's front pole, at the
    inner radius, round the rim, then back at the outer radius.

    Returns
    -------
    points : (rows * columns, 3)
    faces : (f, 3) wound outward (away from the eye) on the outer sheet
    alpha : (n,) the column's margin angle, for the blink angle
    reach : (n,) 0 at the margin to 1 at the far edge, for the blink falloff
    margin : (columns,) ids of the rim's front edge (the lid line)
    """
    alpha = np.linspace(-ALPHA_CORNER, ALPHA_CORNER, columns)
    up, low = _margins(alpha)
    beta = up if upper else low
    m = np.column_stack([np.sin(alpha), np.cos(alpha) * np.sin(beta), np.cos(alpha) * np.cos(beta)])
    gamma_m = np.arccos(np.clip(m[:, 2], -1.0, 1.0))
    psi = np.arctan2(m[:, 1], m[:, 0])
    half = 0.5 * (r_out - r_in)
    mid = 0.5 * (r_out + r_in)
    q = (np.arange(1, sheet_rows + 1) / sheet_rows) ** 1.7
    phi = np.linspace(0.0, np.pi, rim_rows + 1)
    # Row table: (fraction of the way to the far edge, radius, angular bulge).
    reach = np.concatenate([q[::-1], np.zeros(rim_rows + 1), q])
    radius = np.concatenate([np.full(sheet_rows, r_in), mid - half * np.cos(phi), np.full(sheet_rows, r_out)])
    bulge = np.concatenate([np.zeros(sheet_rows), half / mid * np.sin(phi), np.zeros(sheet_rows)])
    gamma = gamma_m[None, :] + reach[:, None] * (GAMMA_FAR - gamma_m[None, :]) - bulge[:, None]
    direction = np.stack([np.sin(gamma) * np.cos(psi), np.sin(gamma) * np.sin(psi),
                          np.cos(gamma)], axis=-1)
    points = (EYE_CENTER + radius[:, None, None] * direction).reshape(-1, 3)
    rows = len(reach)
    ids = np.arange(rows * columns).reshape(rows, columns)
    quads = np.stack([ids[:-1, :-1], ids[:-1, 1:], ids[1:, 1:], ids[1:, :-1]], axis=-1).reshape(-1, 4)
    faces = _quads_to_triangles(quads, points)
    # Orient by the outer sheet's last band: its normals must leave the eye.
    probe = faces[-1]
    tri = points[probe]
    normal = np.cross(tri[1] - tri[0], tri[2] - tri[0])
    if normal @ (tri.mean(axis=0) - EYE_CENTER) < 0:
        faces = faces[:, [0, 2, 1]]
    margin = ids[sheet_rows + rim_rows // 2]
    return (points, faces, np.broadcast_to(alpha, (rows, columns)).reshape(-1),
            np.broadcast_to(reach[:, None], (rows, columns)).reshape(-1), margin)


def _mirror(points):
    out = points.copy()
    out[:, 0] = -out[:, 0]
    return out
