"""The closed forms of DESIGN.md §1, through the Python module."""

import numpy as np
import pytest

import psi
from geometry import diagonal, rotation, volume


@pytest.fixture(scope="module")
def bar():
    """A capped bar: a closed surface with a volume, 2 × 12 × 20 + 2 × 12 triangles."""
    return psi.shapes.bar(12, 20, 0.3, 3.0)


def turned(vertices, axis, angle, shift=(0.0, 0.0, 0.0), scale=1.0):
    """`vertices` scaled about the origin, rotated about `axis`, then shifted."""
    return scale * vertices @ rotation(axis, angle).T + np.asarray(shift)


AXIS = (0.2, 0.9, -0.4)


def test_a_rigid_150_degree_turn_is_the_75_degree_turn_at_the_middle(bar):
    v0, faces = bar
    theta = np.radians(150)
    v1 = turned(v0, AXIS, theta, shift=(0.5, -2.0, 1.0))
    it = psi.Interpolator([v0, v1], faces)
    tol = 1e-9 * diagonal(v0)
    for t in (0.25, 0.5, 0.8):
        # The barycenter follows the blend of the models' barycenters.
        c = (1 - t) * v0.mean(axis=0) + t * v1.mean(axis=0)
        expected = turned(v0 - v0.mean(axis=0), AXIS, t * theta) + c
        assert np.abs(it.frame(t) - expected).max() < tol, t


def test_end_frames_are_the_models(bar):
    v0, faces = bar
    v1 = turned(v0, AXIS, np.radians(150), shift=(0.5, -2.0, 1.0))
    v2 = psi.shapes.bend_bar(v0, faces, 3.0, np.radians(120))
    it = psi.Interpolator([v0, v1, v2], faces)
    tol = 1e-12 * diagonal(v0)
    for t, model in ((0.0, v0), (0.5, v1), (1.0, v2)):
        assert np.abs(it.frame(t) - model).max() < tol, t
    for k, model in enumerate((v0, v1, v2)):
        np.testing.assert_array_equal(it.model(k), model)


def test_a_similarity_scales_and_turns_in_proportion(bar):
    v0, faces = bar
    theta, s = np.radians(100), 1.7
    v1 = turned(v0, AXIS, theta, scale=s)
    it = psi.Interpolator([v0, v1], faces)
    t = 0.4
    c = (1 - t) * v0.mean(axis=0) + t * v1.mean(axis=0)
    expected = turned(v0 - v0.mean(axis=0), AXIS, t * theta, scale=(1 - t) + t * s) + c
    assert np.abs(it.frame(t) - expected).max() < 1e-9 * diagonal(v1)


def test_a_model_interpolated_with_itself_stays_put(bar):
    v0, faces = bar
    it = psi.Interpolator([v0, v0.copy()], faces)
    frames = it.frames(np.linspace(0, 1, 5))
    assert np.abs(frames - v0).max() < 1e-12 * diagonal(v0)


def test_a_key_sequence_is_made_of_its_pairs(bar):
    v0, faces = bar
    v1 = psi.shapes.bend_bar(v0, faces, 3.0, np.radians(90))
    v2 = turned(v1, AXIS, np.radians(60))
    three = psi.Interpolator([v0, v1, v2], faces)
    pair = psi.Interpolator([v0, v1], faces)
    # t = 0.25 is the middle of the first segment.
    assert np.abs(three.frame(0.25) - pair.frame(0.5)).max() < 1e-12 * diagonal(v0)


def test_one_hot_weights_give_that_model(bar):
    v0, faces = bar
    v1 = psi.shapes.bend_bar(v0, faces, 3.0, np.radians(90))
    v2 = turned(v0, AXIS, np.radians(60), scale=1.2)
    it = psi.Interpolator([v0, v1, v2], faces)
    for k, model in enumerate((v0, v1, v2)):
        weights = np.eye(3)[k]
        assert np.abs(it.blend(weights) - model).max() < 1e-9 * diagonal(model), k


def test_the_linear_method_is_the_vertex_wise_blend(bar):
    v0, faces = bar
    v1 = psi.shapes.bend_bar(v0, faces, 3.0, np.radians(150))
    it = psi.Interpolator([v0, v1], faces, method="linear")
    assert it.method == "linear" and it.factor_nonzeros == 0
    np.testing.assert_allclose(it.frame(0.3), 0.7 * v0 + 0.3 * v1, rtol=0, atol=1e-15)


def test_poisson_keeps_the_volume_that_the_linear_blend_loses(bar):
    v0, faces = bar
    v1 = psi.shapes.bend_bar(v0, faces, 3.0, np.radians(150))
    poisson = psi.Interpolator([v0, v1], faces)
    linear = psi.Interpolator([v0, v1], faces, method="linear")
    v = volume(v0, faces)
    kept = volume(poisson.frame(0.5), faces) / v
    lost = volume(linear.frame(0.5), faces) / v
    assert abs(kept - 1) < 0.02, kept
    assert lost < 0.9, lost
