"""A free image offset per feature while posing from video: eq. 8's shape, not its position.

Head-motion removal (:mod:`~sketchrig_nb.video.head_motion`) leaves a few
pixels of error between the mouth and the stable points it is fitted to (a
nod moves the mouth, below the nose, unlike the nose; the nostrils move a
little with the upper lip), and a speaker's upper lip drops a little when the
lips close, which no mouth shape of a 15-shape face can do. Multiplied by
eq. 8's scale (3-4 x on GRID) that is 5-10 px of "both lips moved down". A
rig can only answer it with the one shape that moves the lower lip down, the
jaw: the mouth stays open while the speaker's is shut.

Here every feature group (the lips; the brow and lids of each eye) gets
extra parameters while posing: a translation of all its curve vertices
across the view (left, right, up, down, one-sided like blend shapes; world
units). They are nuisance parameters: the pose fits the feature's *shape*
(the lip gap, the mouth's width), and a common shift of the group is just
one more parameter (the artist prior prices it as it prices a shape). They are posed with the shapes
(one joint eq. 2 solve, so a jaw opening, which moves the lower lip only,
is still told from a shift, which moves both lips) and dropped from the
returned poses (:attr:`~sketchrig_nb.video.VideoAnimation.offsets` keeps
them). They raised the lowest GRID lip-gap correlations most (the site's
"what we tried").
"""
from __future__ import annotations

import dataclasses

import numpy as np

from .._validation import InputError, InputTypeError
from ..rigs.blendshape import BlendShapeRig
from ..surface import SurfaceCurve

__all__ = ["feature_groups", "with_offsets", "animate_with_offsets", "OFFSET_REACH"]

#: The largest offset, as a fraction of the widest group's width on the mesh:
#: residual head motion is a few percent of a face.
OFFSET_REACH = 0.25


def feature_groups(names) -> dict:
    """Curves grouped by feature, from their :data:`~sketchrig_nb.video.FEATURE_NAMES` names.

    ``"mouth"``: every curve with ``lip`` in its name; ``"eye_R"`` and
    ``"eye_L"``: the brow and lids of that side. A curve that fits none is a
    group of its own: the chin (with no offset it carries residual head
    motion into the jaw; in the mouth's group a shift of all three with the
    upper lip raised passes for a jaw). Returns dict group -> tuple of
    curve names, in order.
    """
    groups = {}
    for name in names:
        if "lip" in name:
            key = "mouth"
        elif name.endswith(("_R", "_L")) and name.startswith(("brow", "upper_lid", "lower_lid")):
            key = "eye" + name[-2:]
        else:
            key = name
        groups.setdefault(key, []).append(name)
    return {k: tuple(v) for k, v in groups.items()}


def with_offsets(rig: BlendShapeRig, references: dict, groups: dict, camera=None):
    """The rig over its curves' vertices, plus two translation parameters per group.

    Parameters
    ----------
    rig : BlendShapeRig
    references : dict name -> SurfaceCurve
        The posed curves.
    groups : dict group -> sequence of curve names
        From :func:`feature_groups`.
    camera : Camera, optional
        The view: offsets move along its right and up axes (world x and y
        when omitted).

    Returns
    -------
    compact : BlendShapeRig
        Over only the curves' vertices (posing evaluates nothing else), with
        the rig's d shapes first and then four one-sided translations per
        group, ``offset_<group>+x``, ``-x``, ``+y`` and ``-y``, each in [0,
        :data:`OFFSET_REACH` x the widest group's width] (world units), rest
        0. One-sided, like blend shapes, so that each sits at a bound at rest:
        the artist prior's price is then exact there, and its rule for
        opposing parameters (found from their motions) keeps a shift from
        being undone by its opposite or by a shape moving the other way.
    moved : dict name -> SurfaceCurve
        ``references`` re-indexed to ``compact``'s vertices.

    Raises
    ------
    TypeError
        For a rig that is not a BlendShapeRig or curves that are not SurfaceCurves.
    ValueError
        For a group naming a curve not in ``references``.
    """
    if not isinstance(rig, BlendShapeRig):
        raise InputTypeError(f"offsets need a BlendShapeRig, got {type(rig).__name__}")
    for name, curve in references.items():
        if not isinstance(curve, SurfaceCurve):
            raise InputTypeError(f"references[{name!r}] must be a SurfaceCurve, got {type(curve).__name__}")
    missing = [n for members in groups.values() for n in members if n not in references]
    if missing:
        raise InputError(f"groups name curves {missing} that are not among the references {list(references)}")
    ids = np.unique(np.concatenate([c.vertex_ids for c in references.values()]))
    rest = rig.rest_vertices[ids]
    if camera is None:
        right, up = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    else:
        rotation = np.asarray(camera.rotation, dtype=np.float64)        # columns: camera right, up, back in world
        right, up = rotation[:, 0], rotation[:, 1]
    deltas, names, widths = [rig.deltas[:, ids]], list(rig.names), []
    for group, members in groups.items():
        inside = np.isin(ids, np.unique(np.concatenate([references[n].vertex_ids for n in members])))
        widths.append(float(np.ptp(rest[inside] @ right)))
        for axis, direction in (("+x", right), ("-x", -right), ("+y", up), ("-y", -up)):
            delta = np.zeros((1, len(ids), 3))
            delta[0, inside] = direction
            deltas.append(delta)
            names.append(f"offset_{group}{axis}")
    reach = OFFSET_REACH * max(widths)
    bounds = np.vstack([rig.bounds, np.tile([0.0, reach], (4 * len(groups), 1))])
    compact = BlendShapeRig(rest, np.concatenate(deltas), np.array([[0, 1, 2]]), names, bounds)
    moved = {n: SurfaceCurve(np.searchsorted(ids, c.corners), c.barycentric) for n, c in references.items()}
    return compact, moved


def animate_with_offsets(rig: BlendShapeRig, camera, references: dict, targets, groups: dict | None = None,
                         progress: bool = False, **options):
    """:func:`~sketchrig_nb.video.animate` with a free translation per feature group; offsets dropped after.

    Parameters
    ----------
    rig : BlendShapeRig
    camera : Camera
    references : dict name -> SurfaceCurve
    targets : RetargetedCurves or dict name -> (F, n, 2)
    groups : dict, optional
        :func:`feature_groups` of the references' names by default.
    progress : bool
    **options
        For :func:`~sketchrig_nb.video.animate`; ``active`` (unless
        ``"auto"``) and ``x0`` index the rig's own parameters (the offsets
        are added to them).

    Returns
    -------
    animation : Animation
        Poses of the rig's d parameters only.
    offsets : (F, G, 2) float64
        Each group's translation per frame, world units along the camera's
        right and up, groups in ``groups`` order.
    """
    from .sequence import animate

    groups = feature_groups(references) if groups is None else groups
    posed, moved = with_offsets(rig, references, groups, camera)
    added = np.arange(rig.n_params, posed.n_params)
    if options.get("active") is not None and not isinstance(options["active"], str):      # "auto" finds them
        options["active"] = np.concatenate([np.asarray(options["active"], np.int64).ravel(), added])
    if options.get("x0") is not None:
        options["x0"] = np.r_[np.asarray(options["x0"], np.float64), np.zeros(len(added))]
    full = animate(posed, camera, moved, targets, progress=progress, **options)
    d = rig.n_params
    animation = dataclasses.replace(full, x=full.x[:, :d], names=rig.names,
                                    x_raw=None if full.x_raw is None else full.x_raw[:, :d])
    sided = full.x[:, d:].reshape(len(full.x), len(groups), 2, 2)          # (F, G, axis, +/-)
    return animation, sided[..., 0] - sided[..., 1]

