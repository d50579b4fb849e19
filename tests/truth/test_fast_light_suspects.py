"""fast_light._suspects (the leak repair's neighbour test on one byte per pixel) against
the reference's own `trace._differs_from_a_neighbour` on random state images, edges,
single rows and columns included."""

import numpy as np
import pytest

from shadowcheck.model.buffers import BACKGROUND, FACING_AWAY, LIT, OUTSIDE, SHADOWED
from shadowcheck.truth import trace
from shadowcheck.truth.fast_light import _suspects


@pytest.mark.parametrize("h, w", [(1, 1), (1, 7), (6, 1), (2, 2), (3, 2), (2, 3), (9, 13), (48, 64)])
@pytest.mark.parametrize("shadowed", [0.02, 0.5])
def test_suspects_are_the_references_neighbour_test(h, w, shadowed):
    rng = np.random.default_rng(h * 100 + w)
    states = np.array([BACKGROUND, FACING_AWAY, OUTSIDE, LIT, SHADOWED], np.uint8)
    state = rng.choice(states, size=(h, w), p=[0.2, 0.1, 0.1, 0.6 - shadowed, shadowed])
    traced = (state == LIT) | (state == SHADOWED)
    expected = np.flatnonzero(traced & trace._differs_from_a_neighbour(state == SHADOWED, traced))
    assert np.array_equal(_suspects(state), expected)


def test_a_lone_shadowed_pixel_marks_itself_and_its_eight_lit_neighbours():
    state = np.full((5, 5), LIT, np.uint8)
    state[2, 2] = SHADOWED
    state[1, 1] = BACKGROUND  # untraced: never a suspect
    marked = np.zeros((5, 5), bool)
    marked[1:4, 1:4] = True
    marked[1, 1] = False
    assert np.array_equal(_suspects(state), np.flatnonzero(marked))
