"""A perspective camera that projects exactly as three.js r97 does.

Pixels have their origin at the top-left of the view, x to the right and y
down (the canvas's own coordinates). World units are whatever the mesh uses.
The camera looks down its local -z axis; ``quaternion`` is three.js order
``(x, y, z, w)`` and, with ``position``, defines ``matrixWorld``.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ._typing import ArrayLike, Depths, Pixels, Points
from ._validation import InputError, InputTypeError, as_number, as_pixels, as_points, as_vector, as_whole

__all__ = ["Camera", "as_camera"]


def _quaternion_from_matrix(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternion ``(x, y, z, w)`` of a 3x3 rotation (three.js setFromRotationMatrix)."""
    m = rotation
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 0.5 / np.sqrt(trace + 1.0)
        q = [(m[2, 1] - m[1, 2]) * s, (m[0, 2] - m[2, 0]) * s, (m[1, 0] - m[0, 1]) * s, 0.25 / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    q = np.array(q, dtype=np.float64)
    return q / np.linalg.norm(q)


def _matrix_from_quaternion(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _look_rotation(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Rotation whose -z looks from ``eye`` at ``target`` (three.js Matrix4.lookAt)."""
    z = eye - target
    if np.linalg.norm(z) == 0:
        raise InputError("eye and target must differ, got the same point")
    z = z / np.linalg.norm(z)
    if np.linalg.norm(up) == 0:
        raise InputError("up must be a non-zero direction (roughly up in the view), got (0, 0, 0)")
    up = up / np.linalg.norm(up)  # the nudge below tests for a unit z axis, as three.js does
    x = np.cross(up, z)
    if np.linalg.norm(x) < 1e-12:
        # up is parallel to the view direction: nudge as three.js does.
        z = z + np.array([1e-4, 0.0, 0.0]) if abs(up[2]) == 1 else z + np.array([0.0, 0.0, 1e-4])
        z = z / np.linalg.norm(z)
        x = np.cross(up, z)
        if np.linalg.norm(x) < 1e-12:
            raise InputError(f"up {tuple(up.tolist())} is parallel to the view direction: give an up "
                             "direction across the line from eye to target")
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


@dataclass(frozen=True)
class Camera:
    """A three.js ``PerspectiveCamera`` and the canvas it draws into.

    Parameters
    ----------
    position : (3,) float
        Eye position, world units.
    quaternion : (4,) float
        Orientation ``(x, y, z, w)``; the camera looks down its local -z.
    fov : float
        Vertical field of view in degrees.
    width, height : int
        View size in pixels (canvas and renderer share it).
    near, far : float
        Clip planes, world units.
    zoom : float
        three.js zoom; divides the frustum's half-height.
    target : (3,) float
        The point the camera orbits about (OrbitControls' target).
    """

    position: np.ndarray
    quaternion: np.ndarray
    fov: float = 30.0
    width: int = 640
    height: int = 480
    near: float = 0.1
    far: float = 1000.0
    zoom: float = 1.0
    target: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self):
        position = as_vector(self.position, 3, "position")
        quaternion = as_vector(self.quaternion, 4, "quaternion")
        norm = np.linalg.norm(quaternion)
        if norm == 0:
            raise InputError("quaternion must be non-zero, got (0, 0, 0, 0)")
        target = as_vector(self.target, 3, "target")
        # Canvas sizes up to 2^15 px (WebGL's own limit is lower); a larger one is a typo.
        scalars = {
            "width": as_whole(self.width, "width (pixels)", 1, 32768),
            "height": as_whole(self.height, "height (pixels)", 1, 32768),
            "fov": as_number(self.fov, "fov (degrees)", low=0, high=180, low_open=True, high_open=True),
            "near": as_number(self.near, "near", low=0, low_open=True),
            "far": as_number(self.far, "far"),
            "zoom": as_number(self.zoom, "zoom", low=0, low_open=True),
        }
        if not scalars["near"] < scalars["far"]:
            raise InputError(f"need 0 < near < far, got near={self.near}, far={self.far}")
        for name, value in (("position", position), ("quaternion", quaternion / norm), ("target", target)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        for name, value in scalars.items():
            object.__setattr__(self, name, value)

    # ------------------------------------------------------------------ build
    @classmethod
    def look_at(cls, eye, target, up=(0.0, 1.0, 0.0), fov=30.0, width=640, height=480,
                near=0.1, far=1000.0, zoom=1.0) -> Camera:
        """A camera at ``eye`` looking at ``target`` with ``up`` roughly up (three.js lookAt)."""
        eye = as_vector(eye, 3, "eye")
        target = as_vector(target, 3, "target")
        up = as_vector(up, 3, "up")
        rotation = _look_rotation(eye, target, up)
        return cls(eye, _quaternion_from_matrix(rotation), fov, width, height, near, far, zoom, target)

    def with_size(self, width: int, height: int) -> Camera:
        """The same camera drawing into a canvas of another size."""
        return replace(self, width=width, height=height)

    def orbit(self, azimuth: float = 0.0, elevation: float = 0.0) -> Camera:
        """Orbit about ``target`` as OrbitControls does: degrees about world y, then tilt.

        ``azimuth`` turns the eye about the world up axis (positive: to the
        camera's right going round anticlockwise seen from above);
        ``elevation`` raises the eye towards the pole, clamped short of it.
        """
        azimuth = as_number(azimuth, "azimuth (degrees)")
        elevation = as_number(elevation, "elevation (degrees)")
        offset = self.position - self.target
        radius = np.linalg.norm(offset)
        theta = np.arctan2(offset[0], offset[2]) + np.radians(azimuth)
        phi = np.arccos(np.clip(offset[1] / radius, -1, 1)) - np.radians(elevation)
        phi = np.clip(phi, 1e-3, np.pi - 1e-3)
        new_offset = radius * np.array([np.sin(phi) * np.sin(theta), np.cos(phi), np.sin(phi) * np.cos(theta)])
        return Camera.look_at(self.target + new_offset, self.target, (0, 1, 0), self.fov, self.width,
                              self.height, self.near, self.far, self.zoom)

    def translated(self, offset) -> Camera:
        """The same view of a world moved by ``offset`` (3,): eye and target shifted, orientation and lens kept.

        ``camera.translated(-o)`` is the camera in a frame whose origin is the
        world point ``o``: it projects ``points - o`` exactly where this camera
        projects ``points``.
        """
        offset = as_vector(offset, 3, "offset")
        return replace(self, position=self.position + offset, target=self.target + offset)

    def dolly(self, factor: float) -> Camera:
        """Move the eye towards (factor < 1) or away from the target, keeping orientation."""
        factor = as_number(factor, "dolly factor", low=0, low_open=True)
        position = self.target + (self.position - self.target) * factor
        return replace(self, position=position)

    # --------------------------------------------------------------- matrices
    @property
    def aspect(self) -> float:
        return self.width / self.height

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) camera-to-world rotation (columns: camera x, y, z axes in world)."""
        return _matrix_from_quaternion(self.quaternion)

    @property
    def matrix_world(self) -> np.ndarray:
        """(4, 4) camera-to-world matrix, three.js ``matrixWorld`` (column vectors)."""
        matrix = np.eye(4)
        matrix[:3, :3] = self.rotation
        matrix[:3, 3] = self.position
        return matrix

    @property
    def view_matrix(self) -> np.ndarray:
        """(4, 4) world-to-camera matrix, three.js ``matrixWorldInverse``."""
        matrix = np.eye(4)
        rotation_t = self.rotation.T
        matrix[:3, :3] = rotation_t
        matrix[:3, 3] = -rotation_t @ self.position
        return matrix

    @property
    def projection_matrix(self) -> np.ndarray:
        """(4, 4) OpenGL clip matrix of three.js ``updateProjectionMatrix``."""
        top = self.near * np.tan(np.radians(self.fov) / 2) / self.zoom
        right = top * self.aspect
        n, f = self.near, self.far
        return np.array(
            [
                [n / right, 0, 0, 0],
                [0, n / top, 0, 0],
                [0, 0, -(f + n) / (f - n), -2 * f * n / (f - n)],
                [0, 0, -1, 0],
            ]
        )

    @property
    def forward(self) -> np.ndarray:
        """(3,) unit view direction in world (the camera's -z)."""
        return -self.rotation[:, 2]

    # ------------------------------------------------------------- projection
    def to_camera(self, points: ArrayLike) -> Points:
        """World points (n, 3) in camera coordinates (n, 3); visible points have z < 0."""
        points = as_points(points, "points")
        return (points - self.position) @ self.rotation

    def project(self, points: ArrayLike) -> tuple[Pixels, Depths]:
        """Project world points to pixels.

        Parameters
        ----------
        points : (n, 3) float
            World positions.

        Returns
        -------
        pixels : (n, 2) float
            Canvas pixels, origin top-left, y down.
        depth : (n,) float
            Distance in front of the camera along its view axis (world units);
            negative behind the eye.
        """
        local = self.to_camera(points)
        depth = -local[:, 2]
        top = np.tan(np.radians(self.fov) / 2) / self.zoom
        right = top * self.aspect
        with np.errstate(divide="ignore", invalid="ignore"):
            ndc_x = local[:, 0] / (depth * right)
            ndc_y = local[:, 1] / (depth * top)
        pixels = np.column_stack([(ndc_x + 1) / 2 * self.width, (1 - ndc_y) / 2 * self.height])
        return pixels, depth

    def rays(self, pixels: ArrayLike) -> tuple[Points, Points]:
        """Rays through pixel positions.

        Parameters
        ----------
        pixels : (n, 2) float
            Canvas pixels, origin top-left, y down.

        Returns
        -------
        origins : (n, 3) float
            The eye, repeated (world units).
        directions : (n, 3) float
            Unit directions in world.
        """
        pixels = as_pixels(pixels, "pixels")
        top = np.tan(np.radians(self.fov) / 2) / self.zoom
        right = top * self.aspect
        ndc_x = pixels[:, 0] / self.width * 2 - 1
        ndc_y = 1 - pixels[:, 1] / self.height * 2
        local = np.column_stack([ndc_x * right, ndc_y * top, -np.ones(len(pixels))])
        directions = local @ self.rotation.T
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        origins = np.broadcast_to(self.position, directions.shape).copy()
        return origins, directions

    def unproject(self, pixels: ArrayLike, distances: ArrayLike) -> Points:
        """World points (n, 3) at Euclidean ``distances`` (n,) from the eye along pixel rays."""
        origins, directions = self.rays(pixels)
        distances = as_vector(distances, len(origins), "distances")
        return origins + directions * distances[:, None]

    def distances(self, points: ArrayLike) -> Depths:
        """Euclidean distance (n,) of world points from the eye."""
        points = as_points(points, "points")
        return np.linalg.norm(points - self.position, axis=1)

    # ---------------------------------------------------------------- files
    def to_dict(self) -> dict:
        """A JSON-ready description; ``Camera.from_dict`` restores it exactly."""
        return {
            "position": self.position.tolist(), "quaternion": self.quaternion.tolist(),
            "fov": self.fov, "width": self.width, "height": self.height, "near": self.near,
            "far": self.far, "zoom": self.zoom, "target": self.target.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict) -> Camera:
        return cls(**data)

    def __eq__(self, other):
        if not isinstance(other, Camera):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    def __hash__(self):
        return hash(tuple(np.round(np.concatenate([self.position, self.quaternion]), 12)))


def as_camera(value, name: str = "camera") -> Camera:
    """Check that ``value`` is a :class:`Camera` and return it (the one home of this check).

    Raises
    ------
    InputTypeError
        For anything else, naming what arrived.
    """
    if not isinstance(value, Camera):
        raise InputTypeError(f"{name} must be a sketchrig_nb.Camera (e.g. Camera.look_at(...)), "
                             f"got {type(value).__name__}")
    return value
