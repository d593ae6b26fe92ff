"""Where the real captured data sets live, and how a test asks for one.

The real frames and surveys carry no licence of their own, so they are never committed here.
Tests read them in place from ``$ONELAMP_TEST_DATA_DIR`` (default ``../shared/data`` beside
the repository) and skip, naming the public source, when a set is missing;
``scripts/get-test-data.sh`` fetches them.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ENV_VAR = "ONELAMP_TEST_DATA_DIR"

#: Each data set's folder name and where it comes from.
SOURCES = {
    "luxapose": (
        "the public GitHub repository lab11/vlc-localization: processing/samples/ (the frames), "
        "rooms/test_rig.py (rig.json), phones/cameras/lumia_1020_back.py (camera.json)"
    ),
    "vlpcalibration": "the public GitHub repository ShawnSun95/VLPCalibration: data/",
}


def data_dir() -> Path:
    """The folder holding one sub-folder per data set."""
    given = os.environ.get(ENV_VAR)
    return Path(given).expanduser().resolve() if given else ROOT.parent / "shared" / "data"


def data_set(name: str) -> Path:
    """The folder of data set ``name`` (it may not exist; see :func:`require`)."""
    return data_dir() / name


def missing_reason(name: str) -> str:
    return (
        f"real data set '{name}' not found at {data_set(name)} (from {SOURCES[name]}; set "
        f"{ENV_VAR} or run scripts/get-test-data.sh)"
    )


def require(name: str, *files: str) -> Path:
    """The data set's folder; skips the calling test when it, or one of ``files``, is missing."""
    folder = data_set(name)
    if not folder.is_dir() or any(not (folder / f).exists() for f in files):
        pytest.skip(missing_reason(name))
    return folder


def skip_unless(name: str, *files: str) -> pytest.MarkDecorator:
    """A ``skipif`` mark for tests (or a module's ``pytestmark``) that need data set ``name``."""
    folder = data_set(name)
    absent = not folder.is_dir() or any(not (folder / f).exists() for f in files)
    return pytest.mark.skipif(absent, reason=missing_reason(name))
