"""Articulation weights: eq. 4 and the smooth falloff (weights.py), and what they do to the surface (issue 25)."""
import numpy as np
import pytest
import trimesh

from sketchrig_nb.articulation import make_deformer, select_general, select_regions, select_specific
from sketchrig_nb.camera import Camera
from sketchrig_nb.normals import vertex_normals
from sketchrig_nb.rigs.sketch import SketchRig
from sketchrig_nb.weights import FALLOFFS, cotangent_laplacian, smooth_weights

RNG = np.random.default_rng(25)
CAMERA = Camera.look_at([0, 0, 10], [0, 0, 0], fov=30, width=400, height=400)


def ellipse(center, rx, ry, count=96, noise=0.0):
    t = np.linspace(0, 2 * np.pi, count, endpoint=False)
    points = np.column_stack([center[0] + rx * np.cos(t), center[1] + ry * np.sin(t)])
    return points + RNG.normal(0, noise, points.shape) if noise else points


def tilted_grid(n):
    """A 4 x 4 square of n x n vertices, tilted 46 degrees away from the camera about x.

    Tilted so that the deformers' image-plane motion moves it along its normal too.
    """
    x, y = np.meshgrid(np.linspace(-2, 2, n), np.linspace(-2, 2, n))
    vertices = np.column_stack([x.ravel(), y.ravel() * np.cos(0.8), y.ravel() * np.sin(0.8)])
    index = np.arange(n * n).reshape(n, n)
    a, b, c, d = index[:-1, :-1].ravel(), index[:-1, 1:].ravel(), index[1:, 1:].ravel(), index[1:, :-1].ravel()
    return vertices, np.vstack([np.column_stack([a, b, c]), np.column_stack([a, c, d])])


def largest_normal_jump(vertices, faces, ids):
    """Degrees: the largest angle between the vertex normals at the ends of an edge of the region's own mesh."""
    inside = np.zeros(len(vertices), dtype=bool)
    inside[ids] = True
    sub = faces[inside[faces].all(axis=1)]
    edges = np.unique(np.sort(np.vstack([sub[:, [0, 1]], sub[:, [1, 2]], sub[:, [2, 0]]]), axis=1), axis=0)
    normals = vertex_normals(vertices, sub)
    cosine = np.einsum("ij,ij->i", normals[edges[:, 0]], normals[edges[:, 1]])
    return float(np.degrees(np.arccos(np.clip(cosine, -1, 1))).max())


CENTRE = CAMERA.project(np.zeros((1, 3)))[0][0]
REFERENCE = np.column_stack([np.linspace(CENTRE[0] - 40, CENTRE[0] + 40, 20), np.full(20, CENTRE[1])])


def lift(n, falloff):
    """A deformer lifting the middle of the tilted grid by 20 px; the grid's largest normal jump at α = 1."""
    vertices, faces = tilted_grid(n)
    deformer = make_deformer((vertices, faces), CAMERA, ellipse(CENTRE, 110, 60), ellipse(CENTRE, 55, 14),
                             REFERENCE - [0, 20], REFERENCE, falloff=falloff)
    posed = SketchRig(vertices, faces, [deformer]).deform([1.0])
    return largest_normal_jump(posed, faces, deformer.vertex_ids)


@pytest.mark.parametrize("noise", [0.0, 4.0])
def test_smooth_weights_are_one_on_the_specific_region_zero_outside_and_in_between(noise):
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    camera = Camera.look_at([0, 0, 6], [0, 0, 0], fov=30, width=400, height=400)
    faces = np.asarray(mesh.faces)
    edges = np.vstack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    for _ in range(3):
        centre = RNG.uniform(170, 230, 2)
        general = select_general(mesh, camera, ellipse(centre, RNG.uniform(60, 90), RNG.uniform(50, 80), noise=noise))
        regions = select_specific(general, ellipse(centre, 25, 15, noise=noise / 2))
        w = regions.weights
        assert regions.falloff == "smooth" and w.shape == (len(mesh.vertices),)
        assert np.all((w >= 0) & (w <= 1))
        np.testing.assert_array_equal(w[regions.specific], 1.0)
        outside = np.setdiff1d(np.arange(len(w)), regions.general)
        np.testing.assert_array_equal(w[outside], 0.0)
        between = np.setdiff1d(regions.general, regions.specific)
        assert np.mean(w[between] > 0) > 0.95 and np.mean(w[between] < 1) > 0.95
        # It falls from the specific region to the border: closer to C_s means heavier,
        c = regions.c[np.isin(regions.general, between)]
        assert np.corrcoef(c, w[between])[0, 1] < -0.8
        # and nowhere between rises to a bump (a vertex heavier than every neighbour).
        heaviest = np.zeros(len(w))
        np.maximum.at(heaviest, edges[:, 0], w[edges[:, 1]])
        np.maximum.at(heaviest, edges[:, 1], w[edges[:, 0]])
        assert np.all(w[between] <= heaviest[between] + 1e-12)


def test_smooth_weights_are_flat_at_both_borders():
    """Where eq. 4's ratio leaves each lasso with a slope (a kink), the smooth falloff leaves it flat.

    Measured as the weight's change within 3 px of a lasso over its change
    6 to 9 px away: 1.5 / 7.5 = 0.2 for a straight ramp, less for one that
    starts flat.
    """
    vertices, faces = tilted_grid(121)
    ratios = {}
    for falloff in FALLOFFS:
        regions = select_regions((vertices, faces), CAMERA, ellipse(CENTRE, 110, 60), ellipse(CENTRE, 55, 14),
                                 falloff=falloff)
        w = regions.weights[regions.general]
        between = ~np.isin(regions.general, regions.specific)
        c, g = regions.c, regions.g
        inner = (1 - w[between & (c < 3)].mean()) / (1 - w[between & (c > 6) & (c < 9)].mean())
        outer = w[between & (g < 3)].mean() / w[between & (g > 6) & (g < 9)].mean()
        ratios[falloff] = inner, outer
    assert ratios["paper"] == pytest.approx((0.2, 0.2), abs=0.03)
    assert max(ratios["smooth"]) < 0.75 * min(ratios["paper"])


def test_smooth_falloff_leaves_no_crease_where_eq_4_does():
    """The normal-jump bound: a crease is a jump that stays as the mesh is refined; a smooth bend's halves.

    Lifting a region of a tilted plane, eq. 4's weights leave an edge whose
    normals differ by ~11 degrees at every resolution (the kinks along both
    lassos); the smooth falloff's largest jump falls with the edge length.
    """
    paper = [lift(n, "paper") for n in (81, 161)]
    smooth = [lift(n, "smooth") for n in (81, 161)]
    assert paper[1] > 0.9 * paper[0] > 8.0
    assert smooth[1] < 0.75 * smooth[0]
    assert smooth[1] < 0.65 * paper[1]


def test_cotangent_laplacian_is_exact_on_linear_functions_and_areas_add_up():
    vertices, faces = tilted_grid(21)
    laplacian, areas = cotangent_laplacian(vertices, faces)
    inner = np.flatnonzero((np.abs(vertices[:, 0]) < 1.9) & (np.abs(vertices[:, 1]) < 1.9 * np.cos(0.8)))
    for function in (vertices[:, 0], vertices[:, 1] + 2 * vertices[:, 2]):
        np.testing.assert_allclose((laplacian @ function)[inner], 0.0, atol=1e-9)
    np.testing.assert_allclose(areas.sum(), 16.0)


def test_bad_falloff_requests_raise_sentences():
    vertices, faces = tilted_grid(21)
    with pytest.raises(ValueError, match="falloff must be one of"):
        select_regions((vertices, faces), CAMERA, ellipse(CENTRE, 110, 60), ellipse(CENTRE, 55, 14), falloff="soft")
    with pytest.raises(ValueError, match="specific region must be"):
        smooth_weights(vertices, faces, [0, 1, 2], [5])
    assert FALLOFFS == ("smooth", "paper")
