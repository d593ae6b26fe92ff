"""The walk evaluation through the tracks API (client.evaluate.tracks) scores what the library
scores on the same walk: the API is the filter, and the baselines come from the same data."""

from __future__ import annotations

import json

import numpy as np
import pytest
from sqlalchemy import func, select

from client import OneLampClient
from client.evaluate.tracks import replay_walk, setup_walk, summarize_walks
from server.db.track_models import TrackRecord
from tests.conftest import ADMIN_KEY
from tests.tracking.walk_driver import run_walk, simulate


@pytest.fixture(scope="module")
def walk():
    return simulate(8, duration_s=40.0)


def _client(test_client) -> OneLampClient:
    # The app's in-process transport: the real routes, middleware and database.
    return OneLampClient("http://testserver", ADMIN_KEY, transport=test_client._transport)


def test_the_api_replay_scores_the_librarys_walk(client, walk) -> None:
    with _client(client) as ol:
        setup_walk(ol, walk, "hq")
        setup_walk(ol, walk, "hq")  # set-up is idempotent
        scores = replay_walk(ol, walk, "hq")
    lib = run_walk(walk)
    np.testing.assert_allclose(scores.t, lib.t)
    for method in ("filtered", "smoothed", "dead_reckoning"):
        np.testing.assert_allclose(scores.positions[method], getattr(lib, method), atol=1e-6)
    # The held fix is the server's ellipse-pinhole fix, the library's its own pinhole model.
    assert np.median(np.hypot(*(scores.positions["hold_last"] - lib.hold_last).T)) < 0.05
    assert scores.lamps_used == lib.lamps_used

    table = summarize_walks([scores])
    assert set(table) == {"filtered", "smoothed", "hold_last", "dead_reckoning"}
    assert 0.0 <= table["filtered"]["coverage_95"] <= 1.0
    assert "coverage_95" not in table["hold_last"]
    err = np.hypot(*(lib.filtered - lib.truth).T)
    assert table["filtered"]["p90"] == pytest.approx(np.percentile(err, 90), abs=1e-6)
    # The tracks are deleted after the replay.
    with client.app.state.session_factory() as session:
        assert session.scalar(select(func.count()).select_from(TrackRecord)) == 0


def test_onelamp_eval_walk_prints_the_table(client) -> None:
    from typer.testing import CliRunner

    import client.cli as cli

    def factory(url: str, key: str | None) -> OneLampClient:
        return OneLampClient(url, key, transport=client._transport)

    args = ["--key", ADMIN_KEY, "eval-walk", "--seed", "8", "--duration", "20", "--setup"]
    result = CliRunner().invoke(cli.app, args, obj=factory)
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert lines[0].startswith("seed 8: ")
    summary = json.loads(lines[-1])
    assert set(summary["methods"]) == {"filtered", "smoothed", "hold_last", "dead_reckoning"}
    assert summary["methods"]["filtered"]["p90"] > 0


def test_a_walk_saved_to_disk_replays_as_the_simulated_one(client, tmp_path) -> None:
    from typer.testing import CliRunner

    import client.cli as cli

    def factory(url: str, key: str | None) -> OneLampClient:
        return OneLampClient(url, key, transport=client._transport)

    runner = CliRunner()
    made = runner.invoke(
        cli.app, ["simulate-walk", "--out", str(tmp_path), "--seed", "8", "--duration", "20"]
    )
    assert made.exit_code == 0, made.output
    assert (tmp_path / "walk-8" / "walk.json").is_file()
    base = ["--key", ADMIN_KEY, "eval-walk", "--duration", "20", "--setup"]
    simulated = runner.invoke(cli.app, [*base, "--seed", "8"], obj=factory)
    saved = runner.invoke(cli.app, [*base, "--walk", str(tmp_path / "walk-8")], obj=factory)
    assert simulated.exit_code == 0 and saved.exit_code == 0, (simulated.output, saved.output)
    a, b = json.loads(simulated.output.splitlines()[-1]), json.loads(saved.output.splitlines()[-1])
    assert b["walks"] == [str(tmp_path / "walk-8")]
    assert a["methods"] == b["methods"]  # the same numbers: the file is the walk

    bad = runner.invoke(cli.app, [*base, "--walk", str(tmp_path)], obj=factory)
    assert bad.exit_code != 0 and "walk.json" in bad.output
