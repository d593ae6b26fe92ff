"""Fixtures of the survey tests: synthetic board views (rendered once per session) and the
real photodiode surveys of ``../shared/data/vlpcalibration`` (read in place, never copied)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.realdata import data_set, require
from tests.survey.boards import FLAT_POSES, GOOD_POSES, Renderer, chessboard_views

VLP_DIR = data_set("vlpcalibration")


@pytest.fixture(scope="session")
def renderer() -> Renderer:
    return Renderer()


@pytest.fixture(scope="session")
def good_views(renderer: Renderer) -> list[np.ndarray]:
    return chessboard_views(renderer, GOOD_POSES)


@pytest.fixture(scope="session")
def flat_views(renderer: Renderer) -> list[np.ndarray]:
    return chessboard_views(renderer, FLAT_POSES)


@pytest.fixture(scope="session")
def vlp_dir() -> Path:
    return require("vlpcalibration", "RSS.txt", "RSS_0616.txt")
