"""The demo face's skin: a sculpted cube-sphere head whose mouth is cut open and sewn to a mouth cavity."""
from __future__ import annotations

import numpy as np

from .fields import (
    EYE_CENTER,
    GRID,
    HEAD_CENTER,
    LID_INNER,
    LID_THICKNESS,
    MOUTH_HALF_WIDTH,
    MOUTH_Y,
    _bump,
    _profile,
    _ridge,
    _smoothstep,
    _warp,
)


def _cube_sphere():
    """Directions of a cube-sphere grid, its quads and the front face's id grid.

    Returns
    -------
    directions : (n, 3) unit vectors
    quads : (q, 4) int64, counter-clockwise seen from outside
    front : (nx + 1, ny + 1) int64 ids of the +z face, [i along x, j along y]
    """
    nx, ny, nz = GRID
    # Denser across the face: x around the eyes and mouth, y at mouth and eyes
    # (angle parameters -0.45 and +0.4 seen from HEAD_CENTER), z towards the front.
    wx = _warp(nx, [(1.5, 0.0, 0.6)], symmetric=True)
    wy = _warp(ny, [(0.8, -0.2, 0.7), (1.2, -0.45, 0.2), (1.3, 0.4, 0.3)])
    wz = _warp(nz, [(1.0, 0.75, 0.35)])
    sizes = (nx + 1, ny + 1, nz + 1)
    # (fixed axis, sign, u axis, v axis) with u x v pointing outward.
    specs = [(2, 1, 0, 1), (2, -1, 1, 0), (0, 1, 1, 2),
             (0, -1, 2, 1), (1, 1, 2, 0), (1, -1, 0, 2)]
    # Work in integer grid coordinates: shared cube edges then merge exactly
    # and cheaply (one integer key per point).
    cells, quads, offset = [], [], 0
    for fixed, sign, ua, va in specs:
        nu, nv = sizes[ua], sizes[va]
        grid = np.zeros((nu, nv, 3), dtype=np.int64)
        grid[:, :, ua] = np.arange(nu)[:, None]
        grid[:, :, va] = np.arange(nv)[None, :]
        grid[:, :, fixed] = 0 if sign < 0 else sizes[fixed] - 1
        ids = offset + np.arange(nu * nv).reshape(nu, nv)
        quads.append(np.stack([ids[:-1, :-1], ids[1:, :-1], ids[1:, 1:], ids[:-1, 1:]], axis=-1).reshape(-1, 4))
        cells.append(grid.reshape(-1, 3))
        offset += nu * nv
    cells = np.concatenate(cells)
    keys = (cells[:, 0] * sizes[1] + cells[:, 1]) * sizes[2] + cells[:, 2]
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    cells = cells[first]
    unique = np.column_stack([wx[cells[:, 0]], wy[cells[:, 1]], wz[cells[:, 2]]])
    quads = inverse[np.concatenate(quads)]
    front = inverse[: (nx + 1) * (ny + 1)].reshape(nx + 1, ny + 1)
    directions = unique / np.linalg.norm(unique, axis=1, keepdims=True)
    return directions, quads, front


def _ellipsoid_exit(d, center, semi):
    """Distance from HEAD_CENTER along unit d to the surface of an ellipsoid containing it."""
    o = (HEAD_CENTER - center) / semi
    e = d / semi
    a = np.einsum("ij,ij->i", e, e)
    b = e @ o
    c = o @ o - 1.0
    return (-b + np.sqrt(b * b - a * c)) / a


def _neck_exit(d, center_xz=(0.0, -2.8), radii=(4.7, 5.1), bottom=-14.5, top=1.0):
    """Distance from HEAD_CENTER along d to a capped elliptic cylinder (the neck)."""
    ox = (HEAD_CENTER[0] - center_xz[0]) / radii[0]
    oz = (HEAD_CENTER[2] - center_xz[1]) / radii[1]
    ex, ez = d[:, 0] / radii[0], d[:, 2] / radii[1]
    a = ex * ex + ez * ez
    b = ex * ox + ez * oz
    c = ox * ox + oz * oz - 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        side = np.where(a > 1e-12, (-b + np.sqrt(b * b - a * c)) / a, np.inf)
        cap = np.where(d[:, 1] < 0, (bottom - HEAD_CENTER[1]) / d[:, 1],
                       (top - HEAD_CENTER[1]) / np.maximum(d[:, 1], 1e-12))
    return np.minimum(side, cap)


def _base_head(d):
    """Skin points before the features: a smooth union of cranium, face and neck."""
    radii = np.stack([
        _ellipsoid_exit(d, np.array([0.0, 4.0, -2.6]), np.array([7.5, 9.1, 9.6])),
        _ellipsoid_exit(d, np.array([0.0, -1.8, -0.2]), np.array([6.3, 7.2, 7.6])),
        _neck_exit(d),
    ])
    k = 0.7  # blend width (cm) of the log-sum-exp smooth maximum
    top = radii.max(axis=0)
    r = top + k * np.log(np.exp((radii - top) / k).sum(axis=0))
    p = HEAD_CENTER + r[:, None] * d
    # Narrow the jaw towards the chin; x -> x*s(y, z) with s > 0 cannot fold.
    p[:, 0] *= 1.0 - 0.22 * _smoothstep(-1.0, -8.5, p[:, 1]) * _smoothstep(-3.0, 2.0, p[:, 2])
    return p


def _mouth_line(front_points):
    """Pick the mouth row and corner columns of the front grid.

    Returns (row j, corner columns i0 < i1) with i0, i1 mirror images.
    """
    nx = front_points.shape[0] - 1
    centre = front_points[nx // 2]
    j = int(np.argmin(np.abs(centre[:, 1] - MOUTH_Y)))
    row_x = front_points[:, j, 0]
    i1 = int(np.argmin(np.abs(row_x - MOUTH_HALF_WIDTH)))
    return j, nx - i1, i1


def _lip_fields(x, y, line_x, line_y):
    """Height offsets (cm, towards +z) of the lips around the mouth line."""
    xc = line_x[-1]
    eta = y - np.interp(x, line_x, line_y)
    g = np.sqrt(np.clip(1.0 - (x / xc) ** 2, 0.0, 1.0))
    amplitude = g ** 0.7
    upper_height = np.maximum((0.7 + 0.14 * np.exp(-(((np.abs(x) - 0.5) / 0.35) ** 2))) * g, 0.05)
    lower_height = np.maximum(0.95 * g ** 0.8, 0.05)
    upper = _profile(eta / upper_height, [0.0, 0.12, 0.35, 0.7, 1.0, 1.25, 1.8],
                     [-0.25, 0.14, 0.38, 0.34, 0.14, 0.0, 0.0])
    lower = _profile(-eta / lower_height, [0.0, 0.12, 0.4, 0.75, 1.0, 1.3, 2.2],
                     [-0.25, 0.2, 0.5, 0.4, 0.12, -0.08, 0.0])
    lips = np.where(eta >= 0, upper, lower) * amplitude
    # Keep the lip shapes to the mouth: fade them out well above and below.
    lips *= 1.0 - _smoothstep(1.4, 2.4, np.abs(eta))
    return lips


def _eye_socket(dx, dy, z, front):
    """Skin heights around one eye (offsets dx, dy from its centre, cm).

    Two surfaces joined by a smooth maximum: the face, sunk behind the eye
    inside an almond crease (a steep wall there gives a crisp lid crease),
    and a cover that hugs the lids' outer sphere (continued by its tangent
    cone) just outside the crease, so no lid edge ever shows, and lies
    behind the eyeball inside it.
    """
    outer = LID_INNER + 0.02 + LID_THICKNESS          # the upper lid's outer radius
    r = np.hypot(dx, dy)
    # Almond-scaled radius: the crease sits ~0.95 above/below the centre, ~1.25 to the sides.
    rho = np.hypot(0.93 * dx, dy * np.where(dy > 0, 1.3, 1.37))
    inside = 1.0 - _smoothstep(1.05, 1.35, rho)
    face = z - 0.4 * (1.0 - _smoothstep(1.2, 2.6, rho)) - 2.5 * inside
    r_t = 1.25
    h_t = np.sqrt(outer**2 - r_t**2)
    cover = np.where(r <= r_t, np.sqrt(np.maximum(outer**2 - r * r, 0.0)), h_t - r_t / h_t * (r - r_t))
    cover += EYE_CENTER[2] + 0.1 - 0.65 * inside
    k = 0.12
    smax = np.maximum(face, cover) + k * np.log1p(np.exp(-np.abs(face - cover) / k))
    mask = front * (1.0 - _smoothstep(2.3, 3.0, rho))
    return z + mask * (smax - z)


def _sculpt(p, line_x, line_y):
    """Add the facial features to base skin points (in place on a copy)."""
    p = p.copy()
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    ax = np.abs(x)
    front = _smoothstep(0.5, 4.0, z)
    h = np.zeros(len(p))
    # Broad forms first: brow ridge, cheekbones, cheeks, the forward muzzle, chin.
    for s in (1.0, -1.0):
        h += 0.75 * _ridge(x, y, (s * 1.1, 4.45), (s * 4.8, 4.85), 1.1)
        h += 0.45 * _bump(x, y, s * 3.7, 0.9, 2.3, 1.5)
        h += 0.25 * _bump(x, y, s * 3.1, -1.8, 2.0, 1.7)
        # Lateral orbital rim and temple: flattens the front of the head so
        # the skin can wrap the outer side of the eye.
        h += 1.1 * _bump(x, y, s * 5.2, 2.6, 2.4, 2.8)
    h += 0.3 * _bump(x, y, 0.0, 4.3, 1.4, 1.1)
    h += 0.5 * _bump(x, y, 0.0, 7.0, 6.0, 3.8)
    h += 0.5 * _bump(x, y, 0.0, -3.2, 3.4, 2.6)
    h += 1.0 * _bump(x, y, 0.0, -7.2, 2.4, 1.9)
    z += front * h
    # Eye sockets: the skin over each eye is a mound that hugs the lids'
    # outer sphere (continued as its tangent cone), sunk behind the eyeball
    # inside an almond crease and lifted just over the lids outside it; a
    # smooth maximum with the (deeply dented) face joins it to brow and cheek.
    for side in (1.0, -1.0):
        z[:] = _eye_socket(x - side * EYE_CENTER[0], y - EYE_CENTER[1], z, front)
    # Fine forms on top: nose, nostril wings, folds, lips.
    width = _profile(y, [-1.6, -1.0, -0.5, 0.3, 1.5, 2.8, 3.9], [1.2, 1.4, 1.3, 1.0, 0.9, 0.95, 1.1])
    ridge = _profile(y, [-1.55, -1.3, -0.95, -0.45, -0.1, 0.6, 1.6, 2.6, 3.3, 3.9],
                     [0.0, 0.25, 1.0, 1.7, 1.75, 1.4, 0.95, 0.5, 0.25, 0.0])
    u = np.clip(x / width, -1.0, 1.0)
    h = ridge * (1.0 - u * u) ** 2
    for s in (1.0, -1.0):
        h += 0.75 * _bump(x, y, s * 1.25, -0.8, 0.7, 0.55)
        h -= 0.45 * _bump(x, y, s * 0.5, -1.15, 0.32, 0.22)
        h -= 0.08 * _ridge(x, y, (s * 1.8, -1.0), (s * 3.1, -4.3), 0.6)
        h -= 0.2 * _bump(x, y, s * line_x[-1], line_y[-1], 0.5, 0.4)
    h -= 0.07 * _ridge(x, y, (0.0, -1.4), (0.0, line_y[len(line_y) // 2] + 0.75), 0.3)
    h += _lip_fields(x, y, line_x, line_y)
    z += front * h
    # Ears: sideways rims with a hollow, only on the sides of the head.
    side = _smoothstep(4.5, 6.8, ax)
    ear = 1.2 * _bump(y, z, 1.0, -2.6, 3.0, 1.7) - 0.55 * _bump(y, z, 0.9, -2.4, 1.3, 0.8)
    x += np.sign(x) * side * ear
    p[:, 0], p[:, 2] = x, z
    return p


def _quads_to_triangles(quads, points, split=None):
    """Split each quad along its shorter diagonal (better-shaped triangles).

    ``split`` (q,) may force a diagonal per quad: 0 for corners 0-2, 1 for
    1-3, -1 (or None) to choose the shorter one.
    """
    a, b, c, d = (points[quads[:, k]] for k in range(4))
    ac = np.einsum("ij,ij->i", a - c, a - c)
    bd = np.einsum("ij,ij->i", b - d, b - d)
    use_ac = ac <= bd
    if split is not None:
        use_ac = np.where(split < 0, use_ac, split == 0)
    use_ac = use_ac[:, None]
    first = np.where(use_ac, quads[:, [0, 1, 2]], quads[:, [0, 1, 3]])
    second = np.where(use_ac, quads[:, [0, 2, 3]], quads[:, [1, 2, 3]])
    return np.concatenate([first, second])


def _winding_angle(x, y, line_x, line_y):
    """Angle (rad) the mouth-line polyline subtends at each point, in (-pi, pi).

    Harmonic away from the line, +pi just above it and -pi just below: the
    jump that lets the jaw weight be 0 on the upper lip and 1 on the lower lip
    while staying smooth everywhere else.
    """
    total = np.zeros(len(x))
    for k in range(len(line_x) - 1):
        ax, ay = line_x[k] - x, line_y[k] - y
        bx, by = line_x[k + 1] - x, line_y[k + 1] - y
        total += np.arctan2(ax * by - ay * bx, ax * bx + ay * by)
    return total


def _mouth_cavity(line_points, upper_ids, lower_ids, first_id, rings=10):
    """A closed pouch sewn to the cut: rings from the lips back into the head.

    Ring 0 is the cut itself (upper and lower copies, shared corners); the
    last ring is a single seam where the roof meets the floor.

    Returns
    -------
    points : (m, 3) new vertices (ids ``first_id`` onwards)
    quads : (q, 4) quads, wound to continue the lips' outward orientation
    split : (q,) forced diagonals (see ``_quads_to_triangles``)
    side : (m,) +1 roof, -1 floor, 0 corners and the back seam
    depth : (m,) ring parameter in (0, 1]
    """
    n = len(upper_ids)
    xc = np.abs(line_points[:, 0]).max()
    s = np.clip(line_points[:, 0] / xc, -1.0, 1.0)
    envelope = np.sqrt(1.0 - s * s)
    points, side, depth = [], [], []
    upper_rings, lower_rings = [np.asarray(upper_ids)], [np.asarray(lower_ids)]
    next_id = first_id
    for k in range(1, rings + 1):
        tau = k / rings
        height = 1.25 * np.sin(np.pi * tau) ** 0.6
        spread = 1.0 + 0.12 * np.sin(np.pi * tau)
        base = line_points.copy()
        base[:, 0] *= spread
        base[:, 2] -= 4.2 * tau
        roof = base.copy()
        roof[:, 1] += height * envelope
        floor = base.copy()
        floor[:, 1] -= height * envelope
        if k < rings:
            ring_points = np.concatenate([base[[0, -1]], roof[1:-1], floor[1:-1]])
            ids = next_id + np.arange(len(ring_points))
            first_corner, last_corner = ids[0], ids[1]
            up = np.concatenate([[first_corner], ids[2:n], [last_corner]])
            low = np.concatenate([[first_corner], ids[n:], [last_corner]])
            side.append(np.concatenate([[0.0, 0.0], np.ones(n - 2), -np.ones(n - 2)]))
        else:
            ring_points = base
            ids = next_id + np.arange(n)
            up = low = ids
            side.append(np.zeros(n))
        points.append(ring_points)
        depth.append(np.full(len(ring_points), tau))
        upper_rings.append(up)
        lower_rings.append(low)
        next_id += len(ring_points)
    quads, split = [], []
    for half, rings_ in ((0, upper_rings), (1, lower_rings)):
        for a, b in zip(rings_[:-1], rings_[1:]):
            if half == 0:
                quads.append(np.stack([a[1:], a[:-1], b[:-1], b[1:]], axis=1))
            else:
                quads.append(np.stack([a[:-1], a[1:], b[1:], b[:-1]], axis=1))
            split.append(np.full(n - 1, -1))
    # In the last strip roof and floor share the seam ring, so their corner
    # quads share three vertices: split both through the seam's corner vertex
    # or they would produce the same triangle twice.
    last_upper, last_lower = split[rings - 1], split[2 * rings - 1]
    last_upper[0], last_upper[-1] = 0, 1
    last_lower[0], last_lower[-1] = 1, 0
    return (np.concatenate(points), np.concatenate(quads), np.concatenate(split),
            np.concatenate(side), np.concatenate(depth))


def _skin():
    """The head skin with the mouth cut and the cavity; see the module docstring."""
    directions, quads, front = _cube_sphere()
    base = _base_head(directions)
    row, i0, i1 = _mouth_line(base[front])
    line = front[i0:i1 + 1, row]
    line_x, line_y = base[line, 0], base[line, 1]
    points = _sculpt(base, line_x, line_y)
    # Cut: the lower lip's quads (the band just below the mouth row, between
    # the corners) take copies of the row's inner vertices.
    inner = front[i0 + 1:i1, row]
    copies = len(points) + np.arange(len(inner))
    ny = GRID[1]
    band = np.arange(i0, i1) * ny + (row - 1)  # front-face quads are listed first, [i, j]
    lookup = np.arange(len(points) + len(inner))
    lookup[inner] = copies
    quads[band] = lookup[quads[band]]
    points = np.concatenate([points, points[inner]])
    lower = np.concatenate([[line[0]], copies, [line[-1]]])
    cavity, cavity_quads, split, cavity_side, cavity_depth = _mouth_cavity(points[line], line, lower, len(points))
    cavity_start = len(points)
    points = np.concatenate([points, cavity])
    split = np.concatenate([np.full(len(quads), -1), split])
    quads = np.concatenate([quads, cavity_quads])
    return {
        "points": points, "faces": _quads_to_triangles(quads, points, split), "front": front,
        "mouth_row": row, "corners": (i0, i1), "mouth_upper": line, "mouth_lower": lower,
        "cavity": (cavity_start, len(points)), "cavity_side": cavity_side, "cavity_depth": cavity_depth,
    }
