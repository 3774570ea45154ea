"""Frames in batches, blends, local interpolation, threads and the GIL."""

import threading
import time

import numpy as np
import pytest

import psi
from geometry import diagonal


@pytest.fixture(scope="module")
def models():
    """A bar, the bar bent by 150° and the bar bent back by 90°."""
    v0, faces = psi.shapes.bar(12, 30, 0.3, 3.0)
    v1 = psi.shapes.bend_bar(v0, faces, 3.0, np.radians(150))
    v2 = psi.shapes.bend_bar(v0, faces, 3.0, np.radians(-90))
    return [v0, v1, v2], faces


def test_half_and_half_blend_is_the_middle_frame(models):
    (v0, v1, _), faces = models
    it = psi.Interpolator([v0, v1], faces)
    assert np.abs(it.blend([0.5, 0.5]) - it.frame(0.5)).max() < 1e-12 * diagonal(v0)
    assert np.abs(it.blend([0.8, 0.2]) - it.frame(0.2)).max() < 1e-12 * diagonal(v0)


def test_frames_are_each_frame_bit_for_bit_with_any_thread_count(models):
    vs, faces = models
    it = psi.Interpolator(vs, faces)
    ts = np.linspace(-0.1, 1.1, 19)
    one = it.frames(ts, threads=1)
    assert one.shape == (19, len(vs[0]), 3) and one.dtype == np.float64
    assert one.flags.c_contiguous and one.flags.writeable
    np.testing.assert_array_equal(it.frames(ts, threads=2), one)
    np.testing.assert_array_equal(it.frames(list(ts), threads=7), one)
    for k in (0, 5, 8, 18):
        np.testing.assert_array_equal(it.frame(ts[k]), one[k])


def test_blend_many_is_each_blend(models):
    vs, faces = models
    it = psi.Interpolator(vs, faces)
    w = np.random.default_rng(7).dirichlet(np.ones(3), size=11)
    many = it.blend_many(w, threads=2)
    assert many.shape == (11, len(vs[0]), 3)
    for k in (0, 4, 10):
        np.testing.assert_array_equal(it.blend(w[k]), many[k])


def test_local_interpolation_moves_only_the_painted_part(models):
    (v0, v1, _), faces = models
    # Vertices along the first half of the bar stay (h = 0), the tip follows t.
    h = (v0[:, 0] > 1.5).astype(float)
    it = psi.Interpolator([v0, v1], faces, translation=np.flatnonzero(h == 0))
    frame = it.frame(0.6, h=h)
    frozen = h == 0
    assert np.abs(frame[frozen] - v0[frozen]).max() < 1e-9 * diagonal(v0)
    assert np.abs(frame[~frozen] - v0[~frozen]).max() > 0.1
    # h = 1 everywhere is the global interpolation; t = 1 makes h the transition values.
    barycentric = psi.Interpolator([v0, v1], faces)
    ones = np.ones(len(v0))
    np.testing.assert_allclose(barycentric.frame(0.6, h=ones), barycentric.frame(0.6), atol=1e-12)
    np.testing.assert_array_equal(it.frame(1.0, h=0.6 * h), it.frame(0.6, h=h))
    np.testing.assert_array_equal(it.frames([0.6, 1.0], h=h)[0], frame)


def test_inputs_of_any_dtype_and_layout_are_read(models):
    (v0, v1, _), faces = models
    base = psi.Interpolator([v0, v1], faces).frame(0.5)
    fortran = np.asfortranarray(v1)
    strided = np.repeat(v0, 2, axis=0)[::2]
    lists = psi.Interpolator([strided, fortran], faces.astype(np.uint16).tolist())
    np.testing.assert_array_equal(lists.frame(0.5), base)
    as_float32 = psi.Interpolator([v0.astype(np.float32), v1.astype(np.float32)], faces.astype(np.int32))
    assert np.abs(as_float32.frame(0.5) - base).max() < 1e-5 * diagonal(v0)


def test_the_gil_is_released_while_frames_are_solved():
    v0, v1, faces = psi.shapes.twisted_torus(40_000)
    it = psi.Interpolator([v0, v1], faces)
    window = {}

    def solve():
        window["start"] = time.perf_counter()
        it.frames(np.linspace(0, 1, 48), threads=1)
        window["end"] = time.perf_counter()

    worker = threading.Thread(target=solve)
    ticks = []
    worker.start()
    while worker.is_alive():
        ticks.append(time.perf_counter())
        time.sleep(0.001)
    worker.join()
    # With the GIL held for the whole call, this thread could not have run inside it.
    inside = [t for t in ticks if window["start"] < t < window["end"]]
    assert len(inside) > 3, (len(inside), window["end"] - window["start"])
