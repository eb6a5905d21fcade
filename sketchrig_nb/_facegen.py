"""The procedural demo face: geometry and blend shapes from numpy alone.

Layout (centimetres; y up, the face looks down +z, +x is the character's left):

* **Skin**: a cube-sphere (six gridded cube faces pushed onto a star-shaped
  head, so every quad is nearly square and there is no pole) around the star
  centre ``HEAD_CENTER``. The base head is a smooth union of a cranium, a
  face/jaw mass and a neck (radial functions, so the surface cannot fold);
  features are then sculpted as height-field displacements towards the viewer
  (brow ridge, eye sockets, nose, cheeks, lips, chin) and ears as sideways
  displacements. Grids are denser across the face.
* **Mouth**: one grid row of the front face is cut between the mouth corners
  (its vertices are duplicated, the lower lip uses the copies), and a closed
  pouch, the mouth cavity, is sewn to the cut so that the skin stays one
  closed surface whose lips can part.
* **Eyes**: icosphere eyeballs with a slight cornea, and for each eye an upper
  and a lower eyelid: thick partial spherical shells (inner radius
  ``LID_INNER``) around the eyeball whose margins leave an almond opening.
  The shells reach past the eye's equator, into the socket, so the skin hides
  their far edges.

Blend shapes are displacement fields evaluated at the rest vertices; the
jaw and the lids move by true rotations (jaw about ``JAW_HINGE``, lids about
the eye centre) with per-vertex angles, so distances to the hinge axis and
to the eye centre are preserved exactly at weight 1.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

HEAD_CENTER = np.array([0.0, 0.5, -2.5])
EYE_CENTER = np.array([3.15, 3.0, 4.75])      # the left eye; the right one is mirrored
EYE_RADIUS = 1.2
LID_INNER = 1.33                              # > EYE_RADIUS / cos(blink / 2): no penetration
LID_THICKNESS = 0.13
JAW_HINGE = np.array([0.0, 1.0, -2.0])        # jawOpen rotates about x through this point
JAW_OPEN_DEG = 7.6
MOUTH_Y = -3.3                                # target height of the mouth line
MOUTH_HALF_WIDTH = 2.45
GRID = (64, 72, 40)                            # cube-sphere segments along x, y, z

#: The demo face's shapes, in rig order (ARKit names; _L is the character's left, +x).
SHAPE_NAMES = (
    "jawOpen", "jawLeft", "jawRight", "jawForward", "mouthClose",
    "eyeBlink_L", "eyeBlink_R", "eyeSquint_L", "eyeSquint_R", "eyeWide_L", "eyeWide_R",
    "browInnerUp", "browOuterUp_L", "browOuterUp_R", "browDown_L", "browDown_R",
    "mouthSmile_L", "mouthSmile_R", "mouthFrown_L", "mouthFrown_R", "mouthPucker", "mouthFunnel",
    "mouthLeft", "mouthRight", "cheekPuff", "cheekSquint_L", "cheekSquint_R", "noseSneer_L", "noseSneer_R",
)


@dataclass(frozen=True)
class DemoFace:
    """Everything :func:`build_demo_face` makes (see ``datasets.demo_face``)."""

    vertices: np.ndarray      # (V, 3) float64, cm
    faces: np.ndarray         # (F, 3) int64, counter-clockwise seen from outside
    names: tuple              # (d,) shape names
    deltas: np.ndarray        # (d, V, 3) shape - neutral
    features: dict            # name -> (k,) int64 vertex ids
    anatomy: dict             # hinge, eye centres, part ranges


# --------------------------------------------------------------------------
# Small smooth functions
# --------------------------------------------------------------------------

def _smoothstep(e0, e1, x):
    """0 below e0, 1 above e1 (either order), C1 cubic in between."""
    t = np.clip((np.asarray(x, dtype=float) - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _bump(x, y, cx, cy, rx, ry):
    """Compact C2 bump ``(1 - d^2)^3`` on an axis-aligned ellipse; 0 outside it."""
    u = (x - cx) / rx
    v = (y - cy) / ry
    t = np.maximum(1.0 - (u * u + v * v), 0.0)
    return t * t * t


def _segment_distance(x, y, a, b):
    """Distance in the plane from points (x, y) to the segment a-b."""
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    t = np.clip(((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
    return np.hypot(x - ax - t * dx, y - ay - t * dy)


def _ridge(x, y, a, b, radius):
    """Compact bump along the segment a-b (a capsule), 1 on the segment."""
    d = _segment_distance(x, y, a, b) / radius
    t = np.maximum(1.0 - d * d, 0.0)
    return t * t * t


def _profile(t, knots, values):
    """Smooth (cubic Hermite, Catmull-Rom slopes) interpolation, clamped outside."""
    knots = np.asarray(knots, dtype=float)
    values = np.asarray(values, dtype=float)
    slopes = np.zeros_like(values)
    slopes[1:-1] = (values[2:] - values[:-2]) / (knots[2:] - knots[:-2])
    t = np.clip(np.asarray(t, dtype=float), knots[0], knots[-1])
    i = np.clip(np.searchsorted(knots, t) - 1, 0, len(knots) - 2)
    h = knots[i + 1] - knots[i]
    s = (t - knots[i]) / h
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * values[i] + h10 * h * slopes[i] + h01 * values[i + 1] + h11 * h * slopes[i + 1]


def _rotation_delta(points, center, angles, axis):
    """Displacements rotating points about the axis-parallel line through ``center``.

    ``axis`` is 0 (x) or 1 (y); ``angles`` (rad) may differ per point. Written
    with ``cos - 1 = -2 sin^2(a/2)`` so that a zero angle gives exactly zero
    and small angles lose no precision.
    """
    rel = points - center
    s = np.sin(angles)
    c1 = -2.0 * np.sin(0.5 * np.asarray(angles)) ** 2
    out = np.zeros_like(points)
    if axis == 0:  # y, z turn; positive angles tip +z towards -y
        out[:, 1] = c1 * rel[:, 1] - s * rel[:, 2]
        out[:, 2] = s * rel[:, 1] + c1 * rel[:, 2]
    else:          # z, x turn; positive angles tip +z towards +x
        out[:, 0] = c1 * rel[:, 0] + s * rel[:, 2]
        out[:, 2] = -s * rel[:, 0] + c1 * rel[:, 2]
    return out


# --------------------------------------------------------------------------
# Skin: cube-sphere grid and head shape
# --------------------------------------------------------------------------

def _warp(segments, bumps, symmetric=False):
    """Cube coordinates in [-1, 1], denser where ``bumps`` say.

    ``bumps`` is a sequence of ``(gain, centre, width)``: the sample density
    over the face's angle parameter is ``1 + sum gain * exp(-((t - centre) /
    width)^2)``; samples follow its inverse CDF, and ``tan`` then maps angle to
    the cube so that spacing is even on the sphere.
    """
    fine = np.linspace(-1.0, 1.0, 4001)
    density = np.ones_like(fine)
    for gain, centre, width in bumps:
        density += gain * np.exp(-(((fine - centre) / width) ** 2))
    cdf = np.concatenate([[0.0], np.cumsum((density[1:] + density[:-1]) * 0.5 * np.diff(fine))])
    cdf = cdf / cdf[-1] * 2.0 - 1.0
    t = np.interp(np.linspace(-1.0, 1.0, segments + 1), cdf, fine)
    if symmetric:  # exact mirror symmetry so that _L and _R shapes mirror exactly
        t = 0.5 * (t - t[::-1])
    cube = np.tan(np.pi / 4.0 * t)
    cube[0], cube[-1] = -1.0, 1.0  # tan(pi/4) is not exactly 1 in floating point
    return cube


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


# --------------------------------------------------------------------------
# Eyes and lids (the left eye; the right one is its mirror image)
# --------------------------------------------------------------------------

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


# --------------------------------------------------------------------------
# Assembly
# --------------------------------------------------------------------------

def _assemble():
    """All parts in one vertex list: skin, eyeballs, lids (L upper, L lower, R upper, R lower)."""
    skin = _skin()
    parts, points, faces = {}, [], []

    def add(name, part_points, part_faces):
        start = sum(len(p) for p in points)
        parts[name] = (start, start + len(part_points))
        points.append(part_points)
        faces.append(part_faces + start)

    add("skin", skin["points"], skin["faces"])
    ball, ball_faces = _eyeball()
    add("eyeball_L", ball, ball_faces)
    add("eyeball_R", _mirror(ball), ball_faces[:, [0, 2, 1]])
    lids = {}
    for upper, name in ((True, "upper_lid"), (False, "lower_lid")):
        r_in = LID_INNER + (0.02 if upper else 0.0)
        lids[name] = _lid(upper, r_in, r_in + LID_THICKNESS - (0.0 if upper else 0.02))
    for side in ("L", "R"):
        for name in ("upper_lid", "lower_lid"):
            lid_points, lid_faces = lids[name][0], lids[name][1]
            if side == "R":  # mirror image: reflect x and reverse the winding
                lid_points, lid_faces = _mirror(lid_points), lid_faces[:, [0, 2, 1]]
            add(f"{name}_{side}", lid_points, lid_faces)
    vertices = np.concatenate(points)
    return vertices, np.concatenate(faces).astype(np.int64), parts, skin, lids


# --------------------------------------------------------------------------
# Blend shapes
# --------------------------------------------------------------------------

class _Shapes:
    """Builds the deltas; one method per family of shapes."""

    def __init__(self, vertices, parts, skin, lids):
        self.v = vertices
        self.parts = parts
        self.skin = slice(*parts["skin"])
        self.p = vertices[self.skin]
        x, y, z = self.p.T
        self.front = _smoothstep(0.5, 4.0, z)
        line = skin["mouth_upper"]
        self.line_x, self.line_y = self.p[line, 0], self.p[line, 1]
        self.corner = np.array([self.line_x[-1], self.line_y[-1]])
        self.lip_side = self._lip_side(skin)
        self.jaw = self._jaw_weight(skin)
        self.lids = lids

    # -- weights ---------------------------------------------------------
    def _lip_side(self, skin):
        """+1 on the upper lip, -1 on the lower lip, smooth elsewhere.

        Built from the winding angle of the cut, so it jumps only across the
        cut; near the corners it tends to 0 (both lips move alike there).
        """
        x, y, z = self.p.T
        near = (np.abs(x) < 8.0) & (y > -11.0) & (y < 4.0) & (z > 0.0)
        g = np.zeros(len(x))
        g[near] = _winding_angle(x[near], y[near], self.line_x, self.line_y) / np.pi
        # On the cut itself the angle is undefined: set the sheets' values.
        g[skin["mouth_upper"][1:-1]] = 1.0
        g[skin["mouth_lower"][1:-1]] = -1.0
        g[skin["mouth_upper"][[0, -1]]] = 0.0
        corner_distance = np.minimum(np.hypot(x - self.corner[0], y - self.corner[1]),
                                     np.hypot(x + self.corner[0], y - self.corner[1]))
        g *= _smoothstep(0.0, 0.9, corner_distance) * _smoothstep(0.0, 2.5, z)
        # The pouch: roof +1, floor -1, fading to 0 at its back seam.
        start, stop = skin["cavity"]
        cavity = slice(start - self.parts["skin"][0], stop - self.parts["skin"][0])
        ends = np.abs(np.clip(self.p[cavity, 0] / self.corner[0], -1.0, 1.0))
        g[cavity] = skin["cavity_side"] * (1.0 - ends ** 8) * (1.0 - skin["cavity_depth"] ** 4)
        return g

    def _jaw_weight(self, skin):
        """How much of the jaw rotation each skin vertex follows, in [0, 1]."""
        x, y, z = self.p.T
        eta = y - np.interp(x, self.line_x, self.line_y)
        psi = -3.0 * self.lip_side - eta / 1.6
        w = _smoothstep(-2.5, 2.5, psi)
        # Fade out behind the jaw's angle and down the neck; the skin under
        # the chin (in front of the neck's front, z > 2.3) goes with the jaw.
        w *= _smoothstep(-3.5, -1.0, z) * np.maximum(_smoothstep(-11.5, -9.0, y), _smoothstep(2.4, 4.8, z))
        start, stop = skin["cavity"]
        cavity = slice(start - self.parts["skin"][0], stop - self.parts["skin"][0])
        w[cavity] = 0.5 - 0.5 * self.lip_side[cavity]
        return w

    def _skin_delta(self, field):
        out = np.zeros_like(self.v)
        out[self.skin] = field
        return out

    def _kernel(self, cx, cy, rx, ry):
        x, y, _ = self.p.T
        return self.front * _bump(x, y, cx, cy, rx, ry)

    def _move(self, weight, direction):
        return self._skin_delta(weight[:, None] * np.asarray(direction, dtype=float))

    # -- jaw ------------------------------------------------------------
    def jaw_open(self):
        return self._skin_delta(_rotation_delta(self.p, JAW_HINGE, np.radians(JAW_OPEN_DEG) * self.jaw, 0))

    def jaw_side(self, s):
        return self._skin_delta(_rotation_delta(self.p, JAW_HINGE, s * np.radians(4.0) * self.jaw, 1))

    def jaw_forward(self):
        return self._move(self.jaw, (0.0, 0.0, 0.5))

    def mouth_close(self):
        lips = self._kernel(0.0, self.corner[1], self.corner[0] + 0.8, 1.8)
        lower = lips * self.jaw
        back = _rotation_delta(self.p, JAW_HINGE, -np.radians(JAW_OPEN_DEG) * lower, 0)
        upper = lips * np.clip(self.lip_side, 0.0, 1.0)
        return self._skin_delta(back) + self._move(upper, (0.0, -0.12, 0.0))

    # -- lids -----------------------------------------------------------
    def _lid_delta(self, side, upper_deg, lower_deg):
        """Rotate each lid of one eye about its centre by angles given per column (deg)."""
        out = np.zeros_like(self.v)
        for name, angle in (("upper_lid", upper_deg), ("lower_lid", lower_deg)):
            _, _, alpha, reach, _ = self.lids[name]
            start, stop = self.parts[f"{name}_{side}"]
            rest = self.v[start:stop]
            # Full angle along the margin, none at the far edge: the lid
            # unfolds from the socket instead of swinging out of it.
            falloff = 1.0 - _smoothstep(0.2, 0.9, reach)
            center = EYE_CENTER * (1.0 if side == "L" else np.array([-1.0, 1.0, 1.0]))
            out[start:stop] = _rotation_delta(rest, center, np.radians(angle(alpha)) * falloff, 0)
        return out

    def blink(self, side):
        # The lower lid rises a little; the upper lid comes down to meet it,
        # column by column, so the margins close along their whole length.
        def lower(alpha):
            return -4.0 * _opening(alpha)

        def upper(alpha):
            up, low = _margins(alpha)
            return np.maximum(np.degrees(up - low) + lower(alpha), 0.0)
        return self._lid_delta(side, upper, lower)

    def squint(self, side):
        s = 1.0 if side == "L" else -1.0
        lids = self._lid_delta(side, lambda a: 4.0 * _opening(a), lambda a: -10.0 * _opening(a))
        cheek = self._kernel(s * 3.3, 1.2, 1.9, 1.3)
        return lids + self._move(cheek, (0.0, 0.22, 0.08))

    def wide(self, side):
        return self._lid_delta(side, lambda a: -8.0 * _opening(a), lambda a: 3.0 * _opening(a))

    # -- brows ------------------------------------------------------------
    def brow_inner_up(self):
        x, y, _ = self.p.T
        k = self.front * (_bump(x, y, 1.4, 4.7, 1.9, 1.5) + _bump(x, y, -1.4, 4.7, 1.9, 1.5))
        return self._move(np.minimum(k, 1.0), (0.0, 0.6, 0.05))

    def brow_outer_up(self, s):
        return self._move(self._kernel(s * 3.9, 4.9, 1.9, 1.4), (0.0, 0.55, 0.0))

    def brow_down(self, s):
        x, y, _ = self.p.T
        k = self.front * _ridge(x, y, (s * 0.9, 4.55), (s * 4.8, 4.85), 1.4)
        return self._move(k, (-s * 0.15, -0.45, 0.08))

    # -- mouth ------------------------------------------------------------
    def smile(self, s):
        cx, cy = self.corner
        corner = self._kernel(s * cx, cy, 2.0, 1.7)
        cheek = self._kernel(s * (cx + 0.7), cy + 2.0, 1.8, 1.5)
        return self._move(corner, (s * 0.2, 0.5, -0.2)) + self._move(cheek, (s * 0.05, 0.22, 0.15))

    def frown(self, s):
        cx, cy = self.corner
        corner = self._kernel(s * cx, cy, 1.9, 1.9)
        return self._move(corner, (s * 0.08, -0.45, -0.05))

    def _lips(self):
        """1 over both lips (corners included), fading out over about a centimetre."""
        x, y, _ = self.p.T
        eta = y - np.interp(x, self.line_x, self.line_y)
        return (self.front * (1.0 - _smoothstep(self.corner[0] - 0.2, self.corner[0] + 1.3, np.abs(x)))
                * (1.0 - _smoothstep(0.9, 2.0, np.abs(eta)))), eta

    def pucker(self):
        x = self.p[:, 0]
        k, eta = self._lips()
        d = np.column_stack([-0.55 * np.clip(x / self.corner[0], -1, 1), -0.15 * np.clip(eta, -1, 1),
                             0.6 * (1.0 - 0.4 * np.clip(np.abs(x) / self.corner[0], 0, 1))])
        return self._skin_delta(k[:, None] * d)

    def funnel(self):
        x = self.p[:, 0]
        k, _ = self._lips()
        part = 0.3 * self.lip_side * np.clip(1.0 - (x / self.corner[0]) ** 2, 0.0, 1.0)
        d = np.column_stack([-0.3 * np.clip(x / self.corner[0], -1, 1), part, np.full(len(x), 0.35)])
        return self._skin_delta(k[:, None] * d)

    def mouth_side(self, s):
        cx, cy = self.corner
        return self._move(self._kernel(0.0, cy, cx + 1.6, 2.0), (s * 0.5, 0.0, -0.05))

    def cheek_puff(self):
        total = np.zeros_like(self.v)
        for s in (1.0, -1.0):
            total += self._move(self._kernel(s * 3.7, -2.9, 2.1, 2.2), (s * 0.45, -0.05, 0.4))
        return total

    def cheek_squint(self, s):
        return self._move(self._kernel(s * 3.6, 0.8, 2.0, 1.4), (0.0, 0.3, 0.1))

    def nose_sneer(self, s):
        wing = self._kernel(s * 1.2, -0.1, 1.0, 1.3)
        lip = self._kernel(s * 1.3, -1.7, 1.0, 0.6)
        return self._move(wing, (s * 0.05, 0.3, -0.05)) + self._move(lip, (0.0, 0.12, 0.0))

    def all(self):
        """Every shape in ``SHAPE_NAMES`` order: {name: (V, 3) delta}."""
        shapes = {"jawOpen": self.jaw_open(), "jawLeft": self.jaw_side(1.0), "jawRight": self.jaw_side(-1.0),
                  "jawForward": self.jaw_forward(), "mouthClose": self.mouth_close()}
        sided = [("eyeBlink", self.blink, False), ("eyeSquint", self.squint, False), ("eyeWide", self.wide, False),
                 ("browOuterUp", self.brow_outer_up, True), ("browDown", self.brow_down, True),
                 ("mouthSmile", self.smile, True), ("mouthFrown", self.frown, True),
                 ("cheekSquint", self.cheek_squint, True), ("noseSneer", self.nose_sneer, True)]
        for name, make, signed in sided:
            for side, s in (("L", 1.0), ("R", -1.0)):
                shapes[f"{name}_{side}"] = make(s if signed else side)
        shapes.update({"browInnerUp": self.brow_inner_up(), "mouthPucker": self.pucker(),
                       "mouthFunnel": self.funnel(), "mouthLeft": self.mouth_side(1.0),
                       "mouthRight": self.mouth_side(-1.0), "cheekPuff": self.cheek_puff()})
        return {name: shapes[name] for name in SHAPE_NAMES}


# --------------------------------------------------------------------------
# Features
# --------------------------------------------------------------------------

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
            vertices, band, lo, hi, lambda x: 4.5 + 0.45 * np.sin(np.pi * np.clip((np.abs(x) - 0.9) / 4.3, 0, 1) * 0.85))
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


def build_demo_face() -> DemoFace:
    """Generate the demo face: geometry, 29 shapes, features and anatomy."""
    vertices, faces, parts, skin, lids = _assemble()
    shapes = _Shapes(vertices, parts, skin, lids).all()
    names = tuple(shapes)
    deltas = np.stack([shapes[name] for name in names])
    anatomy = {
        "jaw_hinge_point": JAW_HINGE.copy(),
        "jaw_hinge_axis": np.array([1.0, 0.0, 0.0]),
        "jaw_open_degrees": JAW_OPEN_DEG,
        "eye_center_L": EYE_CENTER.copy(),
        "eye_center_R": EYE_CENTER * np.array([-1.0, 1.0, 1.0]),
        "eye_radius": EYE_RADIUS,
        "lid_radius": LID_INNER,
        "parts": dict(parts),
        "mouth_cavity": skin["cavity"],
    }
    features = _features(vertices, parts, skin, lids)
    return DemoFace(vertices, faces, names, deltas, features, anatomy)
