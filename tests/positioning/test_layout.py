"""Symmetries of a lamp layout (positioning/layout): which other lamps a turned and shifted
camera would see exactly where it saw the first ones."""

from __future__ import annotations

import numpy as np
import pytest

from server.positioning.layout import rigid_rivals


def _grid(nx: int, ny: int, spacing: float, z: float = 2.8) -> np.ndarray:
    return np.array([(spacing * i, spacing * j, z) for i in range(nx) for j in range(ny)])


@pytest.mark.parametrize("spacing", [0.6, 0.9, 1.2])
def test_a_square_of_a_square_grid_has_turned_and_shifted_rivals(spacing: float) -> None:
    layout = _grid(4, 3, spacing)
    seen = layout[[0, 3, 4, 1]]  # one grid square
    rivals = rigid_rivals(seen, layout)
    # 6 squares in a 4 x 3 grid, each reachable by 4 turns, less the identity.
    assert len(rivals) == 6 * 4 - 1
    for images in rivals:
        assert len(set(images.tolist())) == 4
        moved = layout[images]
        assert np.allclose(np.linalg.norm(moved[0] - moved[2]), np.linalg.norm(seen[0] - seen[2]))


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_an_irregular_layout_pins_the_lamps_seen(seed: int) -> None:
    rng = np.random.default_rng(seed)
    layout = np.column_stack([rng.uniform(0, 8, (20, 2)), np.full(20, 2.8)])
    assert rigid_rivals(layout[:4], layout) == []


def test_a_mirror_image_is_no_rival() -> None:
    # An L of three lamps: its mirror image is in the layout, but no turn makes it.
    layout = np.array([(0, 0, 3), (1, 0, 3), (0, 2, 3), (5, 0, 3), (4, 0, 3), (5, 2, 3)], float)
    assert rigid_rivals(layout[:3], layout) == []


def test_lamps_at_another_height_are_no_rivals() -> None:
    layout = np.vstack([_grid(2, 1, 1.0, 2.8), _grid(2, 1, 1.0, 3.4) + np.array([5.0, 0.0, 0.0])])
    rivals = rigid_rivals(layout[:2], layout)
    assert [r.tolist() for r in rivals] == [[1, 0]]  # only the half turn onto itself


def test_fewer_than_two_lamps_have_no_rivals() -> None:
    layout = _grid(3, 3, 1.0)
    assert rigid_rivals(layout[:1], layout) == []
