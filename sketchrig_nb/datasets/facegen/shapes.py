"""The demo face's 29 blend shapes, as displacement fields evaluated at the rest vertices."""
from __future__ import annotations

import numpy as np

from .eyes import _margins, _opening
from .fields import EYE_CENTER, JAW_HINGE, JAW_OPEN_DEG, _bump, _ridge, _rotation_delta, _smoothstep
from .skin import _winding_angle

#: The demo face's shapes, in rig order (ARKit names; _L is the character's left, +x).
SHAPE_NAMES = (
    "jawOpen", "jawLeft", "jawRight", "jawForward", "mouthClose",
    "eyeBlink_L", "eyeBlink_R", "eyeSquint_L", "eyeSquint_R", "eyeWide_L", "eyeWide_R",
    "browInnerUp", "browOuterUp_L", "browOuterUp_R", "browDown_L", "browDown_R",
    "mouthSmile_L", "mouthSmile_R", "mouthFrown_L", "mouthFrown_R", "mouthPucker", "mouthFunnel",
    "mouthLeft", "mouthRight", "cheekPuff", "cheekSquint_L", "cheekSquint_R", "noseSneer_L", "noseSneer_R",
)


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
