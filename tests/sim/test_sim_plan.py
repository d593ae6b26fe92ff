"""``simulate`` says how many frames, images and megabytes it will write before it starts, and
the numbers are those it then writes."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from client.cli import app
from client.sim.dataset import plan_simulation, simulate


def _bytes(root: Path) -> int:
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file())


@pytest.mark.parametrize("frames", [True, False])
def test_the_plan_matches_what_is_written(tmp_path: Path, frames: bool) -> None:
    plan = plan_simulation("chen2024", 3, frames=frames, limit=2)
    summary = simulate("chen2024", tmp_path, 3, frames=frames, limit=2)
    assert (plan.frames, plan.images) == (summary.frames, summary.images)
    assert (plan.width, plan.height) == (4160, 3120)
    written = _bytes(tmp_path)
    if frames:
        # Lamps add a little to each image; the estimate is the background frame's size.
        assert 0.7 * written < plan.estimated_bytes < 1.3 * written
    else:
        assert plan.images == 0 and plan.estimated_bytes < 10 * written


def test_simulate_says_what_it_will_write_first(tmp_path: Path) -> None:
    result = CliRunner().invoke(
        app, ["simulate", "chen2024", "--out", str(tmp_path / "d"), "--limit", "2", "--seed", "1"]
    )
    assert result.exit_code == 0, result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    first = re.fullmatch(
        r"chen2024: writing 2 frames, (\d+) images of 4160x3120 \(about ([\d.]+) MB\) to .*",
        lines[0],
    )
    assert first is not None, result.output
    assert int(first.group(1)) == len(list((tmp_path / "d" / "frames").iterdir()))
    assert float(first.group(2)) == pytest.approx(_bytes(tmp_path / "d") / 1e6, rel=0.3)
    # The summary comes after the plan (rich may wrap it).
    assert result.output.index("chen2024: 2 frames,") > result.output.index("writing 2 frames")
