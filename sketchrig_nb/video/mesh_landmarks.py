"""A face mesh's 68 landmark vertices, found by the video's own detector on renders of its rest face.

Eq. 8 maps the speaker's curves onto curves on the mesh drawn through the
same 68 landmarks (:func:`.auto.landmark_references`). A rig from another
tool ships no landmark ids, so they are found the way a person would mark
them: the rest face is rendered with the package's own rasteriser
(:func:`~sketchrig_nb.render.snapshot`) from in front and from a few nearby
views, dlib's 68-point predictor (:mod:`.detect`) reads each picture, and
each landmark pixel is carried back to the visible vertex of the skin (the
pieces of the mesh most picks fall on, not an eyeball or a lid's shell)
that projects nearest to it. A landmark's vertex is the one nearest the
median, over the views, of its picks: one view's misreading does not move it.

The light comes from above the camera, as in most photographs: it shades
under the brows, the nose and the lower lip, which is what the detector,
trained on photographs, reads on a surface with no texture.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import InputError
from ..camera import Camera
from ..render.raster import render_buffers
from ..render.snapshot import snapshot

__all__ = ["MeshLandmarks", "find_landmarks", "LANDMARK_VIEWS"]

#: (azimuth, elevation) in degrees about the face's front view: a 3 x 3 fan, 12 deg left and right,
#: 6 deg up and down, the range over which the detector reads a face as well as from the front.
LANDMARK_VIEWS = tuple((azimuth, elevation) for azimuth in (-12, 0, 12) for elevation in (-6, 0, 6))

#: World direction towards the light: from above and in front (a face's y is up, its front +z).
LIGHT = (0.0, 1.0, 1.0)

#: The directions a face may look in, tried in turn: glTF's and ICT's front (+z), then the others.
FRONTS = ((0.0, 0.0, 1.0), (0.0, 0.0, -1.0), (1.0, 0.0, 0.0), (-1.0, 0.0, 0.0))

#: Fewest of the picks (a fraction) a piece of the mesh must hold to count as skin (:func:`_skin`):
#: ICT's eyeball and lid shells hold 1-3 of 68 each, its skin all the rest.
SKIN_SHARE = 0.2

#: Pixels of the picture's side that the detected face box is framed to fill for the views.
FACE_PIXELS = 330


@dataclass(frozen=True)
class MeshLandmarks:
    """The 68 landmark vertices :func:`find_landmarks` found, and how sure each is.

    Attributes
    ----------
    ids : (68,) int64
        Vertex ids in the Multi-PIE markup (:data:`.landmarks.LANDMARK_LAYOUTS` ``"68"``).
    spread : (68,) float
        World distance, median over the views, of each view's pick from the
        chosen vertex: how much the views disagree (ICT: about 0.1 cm on
        the lips and nose).
    views : int
        How many of the views the detector found the face in.
    camera : Camera
        The front view the others were orbited from, framed on the face.
    """

    ids: np.ndarray
    spread: np.ndarray
    views: int
    camera: Camera


def find_landmarks(vertices, faces, views=LANDMARK_VIEWS, size: int = 640) -> MeshLandmarks:
    """Find a face mesh's 68 landmark vertices with the detector, from renders (module docstring).

    Parameters
    ----------
    vertices : (V, 3) float
        The rest face (world units; y up).
    faces : (f, 3) int
    views : sequence of (azimuth, elevation) degrees
        Orbits of the front view to render; the front itself should be among them.
    size : int
        The renders' side in pixels.

    Returns
    -------
    MeshLandmarks

    Raises
    ------
    InputError
        When the detector finds no face in front of the mesh from any of
        :data:`FRONTS`, or in none of the views.
    ImportError
        Without the ``video`` extra (:data:`.detect.INSTALL_HINT`).
    """
    from .detect import detect_image_landmarks

    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) < 3:
        raise InputError(f"vertices must be (V, 3) with V >= 3, got shape {vertices.shape}")
    views = [tuple(float(a) for a in view) for view in views]
    if not views or any(len(view) != 2 for view in views):
        raise InputError("views must be one or more (azimuth, elevation) pairs in degrees")
    front = _framed_front(vertices, faces, size, detect_image_landmarks)
    seen = []
    for azimuth, elevation in views:
        camera = front.orbit(azimuth, elevation)
        pixels = detect_image_landmarks(_render(vertices, faces, camera))
        if pixels is not None:
            seen.append((camera, pixels))
    if not seen:
        raise InputError("the face detector found no face in the renders of the mesh's rest face")
    skin = _skin(vertices, faces, [_nearest_visible(vertices, faces, c, p) for c, p in seen])
    picks = np.stack([vertices[_nearest_visible(vertices, faces, c, p, skin)] for c, p in seen])
    on_skin = np.flatnonzero(skin)
    ids = _sided(vertices, faces, on_skin[_nearest(vertices[on_skin], np.median(picks, axis=0))])
    spread = np.median(np.linalg.norm(picks - vertices[ids], axis=-1), axis=0)
    return MeshLandmarks(ids, spread, len(picks), front)


#: Inner-lip landmarks and the outer-lip landmark on their side (Multi-PIE numbering): a mouth modelled
#: closed has an upper and a lower vertex at each point of its slit, and each inner landmark takes its own.
LIP_SIDES = {61: 51, 62: 51, 63: 51, 65: 57, 66: 57, 67: 57}


def _nearest(vertices, points) -> np.ndarray:
    """(n,) int64 ids of the vertices nearest each of ``points`` (n, 3)."""
    return np.argmin(((vertices[None] - points[:, None]) ** 2).sum(axis=-1), axis=1).astype(np.int64)


def _sided(vertices, faces, ids) -> np.ndarray:
    """``ids`` with each inner-lip landmark moved to its side's copy of a doubled vertex (:data:`LIP_SIDES`).

    Of the vertices at the chosen one's position (within 1e-6 of the
    mesh's size), the one whose ring of faces lies nearest the outer-lip
    landmark on its side: the upper lip's for 61-63, the lower's for 65-67.
    """
    ids = ids.copy()
    tolerance = 1e-6 * float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    centroids = vertices[faces].mean(axis=1)
    for landmark, side in LIP_SIDES.items():
        copies = np.flatnonzero(np.linalg.norm(vertices - vertices[ids[landmark]], axis=1) <= tolerance)
        if len(copies) < 2:
            continue
        reach = [np.linalg.norm(centroids[(faces == c).any(axis=1)].mean(axis=0) - vertices[ids[side]])
                 for c in copies]
        ids[landmark] = copies[int(np.argmin(reach))]
    return ids


def _skin(vertices, faces, picks) -> np.ndarray:
    """(V,) bool: the vertices of the mesh's pieces that hold at least :data:`SKIN_SHARE` of the views' picks.

    Landmarks lie on the skin. A face mesh often carries its eyeballs, lashes
    or lid-occlusion shells as pieces of their own that meet the skin at the
    eyes' rims, and at an eye's corner the picture shows them in front of
    the skin (on ICT, eye landmarks were picked on them, up to 7 mm in front
    of its own ids). Each holds a few picks; the skin holds most, and a skin
    cut into a few large pieces (UV seams duplicate vertices) keeps them all.
    ``picks`` is a list of (68,) vertex ids, one per view. Pieces are
    vertices joined by faces.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    rows = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2]])
    columns = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0]])
    graph = coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, columns)), shape=(len(vertices),) * 2)
    labels = connected_components(graph, directed=False)[1]
    held = np.bincount(labels[np.concatenate(picks)], minlength=labels.max() + 1)
    return np.isin(labels, np.flatnonzero(held >= SKIN_SHARE * held.sum()))


def _render(vertices, faces, camera) -> np.ndarray:
    """(H, W, 3) uint8: the rest face lit from above, as the detector sees it."""
    return snapshot(vertices, faces, camera, light=LIGHT)


def _framed_front(vertices, faces, size, detect) -> Camera:
    """The front view framed on the face: the first of :data:`FRONTS` the detector finds a face from."""
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    centre, extent = (low + high) / 2, float(np.linalg.norm(high - low))
    fov = 20.0
    distance = 0.65 * extent / np.tan(np.radians(fov / 2))
    for direction in FRONTS:
        camera = Camera.look_at(centre + distance * np.asarray(direction), centre, fov=fov, width=size, height=size)
        box = _face_box(_render(vertices, faces, camera), detect)
        if box is None:
            continue
        face_id, _, barycentric = render_buffers(vertices, faces, camera)
        column, row = int(box[0]), int(box[1])
        if face_id[row, column] < 0:
            continue
        aim = barycentric[row, column] @ vertices[faces[face_id[row, column]]]
        closer = np.linalg.norm(np.asarray(camera.position) - aim) * box[2] / FACE_PIXELS
        return Camera.look_at(aim + closer * np.asarray(direction), aim, fov=fov, width=size, height=size)
    raise InputError("the face detector found no face on this mesh: rendered from in front (+z), behind, "
                     "left and right, no view reads as a face; animate_video needs a face mesh, or give "
                     "landmark_vertices= (68 vertex ids)")


def _face_box(image, detect):
    """(centre x, centre y, width) px of the landmarks the detector finds in ``image``; None without a face."""
    pixels = detect(image)
    if pixels is None:
        return None
    low, high = pixels.min(axis=0), pixels.max(axis=0)
    return ((low[0] + high[0]) / 2, (low[1] + high[1]) / 2, float(max(high - low)))


def _nearest_visible(vertices, faces, camera, pixels, allowed=None) -> np.ndarray:
    """(68,) ids of the visible vertices (among ``allowed``, (V,) bool) that project nearest ``pixels`` (68, 2).

    Nearest in the picture rather than under the pixel: an eye or a mouth
    with no inside (a hole in the mesh) shows the background, yet its
    corners are vertices on the rim.
    """
    face_id = render_buffers(vertices, faces, camera)[0]
    visible = np.unique(faces[face_id[face_id >= 0]])
    if allowed is not None:
        visible = visible[allowed[visible]]
    projected = camera.project(vertices[visible])[0]
    squared = ((projected[None] - pixels[:, None]) ** 2).sum(axis=-1)
    return visible[np.argmin(squared, axis=1)]
