"""Symmetries of a lamp layout (positioning/layout): which other lamps a turned and shifted
camera would see exactly where it saw the first ones."""

from __future__ import annotations

import numpy as np
import pytest

from server.positioning.layout import rigid_rivals


def _grid(nx: int, ny: int, spacing: float, z: float = 2.8) -> np.ndarray:
    return np.array([(spacing * i, spacing * j, z) for i in range(nx) for j in range(ny)])


@pytest.mark.parametrize("spacing", [0.6, 0.9, 1.2])
def test_a_square_of_a_square_grid_has_turned_shifted_and_scaled_rivals(spacing: float) -> None:
    layout = _grid(4, 3, spacing)
    seen = layout[[0, 3, 4, 1]]  # one grid square, corners in turn
    rivals = {tuple(r.tolist()) for r in rigid_rivals(seen, layout)}
    # Turned by 90 degrees within the same square; shifted to the next one.
    assert (3, 4, 1, 0) in rivals and (3, 6, 7, 4) in rivals
    # The diamond through the four neighbours of lamp 4 (scale sqrt 2) and the square of
    # twice the side: a camera farther below sees either exactly as the first square.
    assert any(set(r) == {1, 3, 5, 7} for r in rivals)
    assert any(set(r) == {0, 6, 8, 2} for r in rivals)
    # 6 squares, 2 diamonds and 2 double squares, 4 turns each, less the identity.
    assert len(rivals) == 10 * 4 - 1
    for r in rivals:
        assert len(set(r)) == 4


def test_lamps_at_several_heights_have_only_rigid_rivals() -> None:
    layout = _grid(4, 3, 0.9)
    layout[4, 2] = layout[1, 2] = 3.1  # two lamps of the square hang higher...
    layout[7, 2] = layout[10, 2] = 3.1  # ...and so do the next square's
    seen = layout[[0, 3, 4, 1]]
    rivals = {tuple(r.tolist()) for r in rigid_rivals(seen, layout)}
    assert (3, 6, 7, 4) in rivals  # the shift onto the next square keeps every height
    assert not any(set(r) == {1, 3, 5, 7} for r in rivals)  # no scaled copy


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_an_irregular_layout_pins_the_lamps_seen(seed: int) -> None:
    rng = np.random.default_rng(seed)
    layout = np.column_stack([rng.uniform(0, 8, (20, 2)), np.full(20, 2.8)])
    assert rigid_rivals(layout[:4], layout) == []


def test_a_mirror_image_is_no_rival() -> None:
    # An L of three lamps and, far off, its mirror image: no turn, shift or scale makes it.
    layout = np.array(
        [(0, 0, 3), (1, 0, 3), (0, 1.5, 3), (10, 0, 3), (9, 0, 3), (10, 1.5, 3)], dtype=float
    )
    assert rigid_rivals(layout[:3], layout) == []
    # The same L turned by a half turn is one.
    turned = np.vstack([layout[:3], [(10, 0, 3), (9, 0, 3), (10, -1.5, 3)]])
    assert [r.tolist() for r in rigid_rivals(turned[:3], turned)] == [[3, 4, 5]]


def test_a_copy_at_another_height_is_a_rival_only_as_a_whole() -> None:
    pair = _grid(2, 1, 1.0, 2.8)
    raised = pair + np.array([5.0, 0.0, 0.6])  # the whole pair higher: a camera 0.6 m higher
    tilted = np.array([(10.0, 0.0, 2.8), (11.0, 0.0, 3.4)])  # one lamp of it higher only
    layout = np.vstack([pair, raised, tilted])
    rivals = {tuple(r.tolist()) for r in rigid_rivals(pair, layout)}
    assert rivals == {(1, 0), (2, 3), (3, 2)}


def test_fewer_than_two_lamps_have_no_rivals() -> None:
    layout = _grid(3, 3, 1.0)
    assert rigid_rivals(layout[:1], layout) == []
