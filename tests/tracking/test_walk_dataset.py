"""Walk data sets on disk (client.sim.walk.save_walk / load_walk): a saved walk is the walk."""

from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from client.sim.walk import WALK_FORMAT, WalkConfig, load_walk, save_walk, simulate_walk


def test_a_saved_walk_loads_back_exactly(tmp_path: Path) -> None:
    config = WalkConfig(duration_s=15.0, area="office", misid_rate=0.1)
    walk = simulate_walk(config, 3)
    save_walk(walk, tmp_path / "w", seed=3, config=config)
    back = load_walk(tmp_path / "w")
    for f in fields(walk):
        a, b = getattr(walk, f.name), getattr(back, f.name)
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, b), f.name
        else:
            assert a == b, f.name
    meta = json.loads((tmp_path / "w" / "walk.json").read_text())
    assert meta["format"] == WALK_FORMAT and meta["seed"] == 3
    assert meta["config"]["area"] == "office"
    assert any(o["misidentified"] for o in meta["observations"])
    assert load_walk(tmp_path / "w" / "walk.json").t.size == walk.t.size


def test_what_is_not_a_walk_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"walk\.json"):
        load_walk(tmp_path)
    (tmp_path / "walk.json").write_text(json.dumps({"format": "other/1"}))
    with pytest.raises(ValueError, match=r"onelamp-walk/1"):
        load_walk(tmp_path)
