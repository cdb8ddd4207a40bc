"""Separating synthetic people: every frame ends under the tolerance, horizontally and smoothly."""

import numpy as np
import pytest
import trimesh

from avatarpose_core.synth.contact import separate_people


@pytest.fixture(scope="module")
def sphere():
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=0.1)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def test_separation_brings_every_frame_under_the_tolerance(sphere):
    v, f = sphere
    frames = np.stack([v + [o, 0.0, 0.0] for o in (0.25, 0.18, 0.15, 0.19)])  # person B per frame
    verts = np.stack([np.repeat(v[None], 4, axis=0), frames])
    shifts, before, after = separate_people(verts, f, tolerance=0.01)
    assert before.max() == pytest.approx(0.05, abs=1e-3)
    assert after.max() <= 0.01
    assert np.all(shifts[..., 2] == 0)  # horizontal only: feet stay on the floor
    assert np.abs(np.diff(shifts[1, :, 0])).max() < 0.05  # smoothed over time
