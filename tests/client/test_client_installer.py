"""The installer's workflow through the ``onelamp`` CLI, without curl, against a real app:
create a building and a level, import the CSV that ``onelamp lamps template`` prints, add a
lamp, set and test a georeference (docs/api.md#lamps, docs/conventions.md#georeference)."""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

import client.cli as cli
from client import OneLampClient

KEY = "Zq8#Lm2!Vx7$Np4@Rt6^Wb1&Hc9*Jd3%"


class Installer:
    """Runs CLI commands against one in-process app (its TestClient's transport)."""

    def __init__(self, transport: Any) -> None:
        self.transport = transport
        self.runner = CliRunner()

    def factory(self, url: str, key: str | None) -> OneLampClient:
        return OneLampClient(url, key, transport=self.transport, max_retries=0)

    def __call__(self, *args: str, ok: bool = True) -> Any:
        env = {"ONELAMP_URL": "http://testserver", "ONELAMP_API_KEY": KEY}
        result = self.runner.invoke(cli.app, list(args), obj=self.factory, env=env)
        if ok:
            assert result.exit_code == 0, (args, result.output, result.exception)
        return result


@pytest.fixture
def onelamp(sqlite_url: str) -> Iterator[Installer]:
    from fastapi.testclient import TestClient

    from server.app import create_app
    from server.db.migrate import upgrade
    from server.db.session import make_engine
    from server.settings import Settings

    engine = make_engine(sqlite_url)
    upgrade(engine)
    engine.dispose()
    app = create_app(Settings(database_url=sqlite_url, admin_key=KEY, seed_demo=False))
    with TestClient(app) as client:
        yield Installer(client._transport)


def test_template_columns_are_the_import_columns() -> None:
    from server.services.lamp_import import CSV_COLUMNS

    assert list(cli.LAMP_CSV_COLUMNS) == CSV_COLUMNS
    header = cli.lamp_csv_template().splitlines()[0]
    assert header.split(",") == CSV_COLUMNS


def test_a_building_from_nothing_to_a_tested_georeference(
    onelamp: Installer, tmp_path: Path
) -> None:
    assert (
        "created building site" in onelamp("buildings", "create", "site", "--name", "Site").stdout
    )
    onelamp("levels", "create", "site", "0", "--name", "G")
    levels = json.loads(onelamp("levels", "list", "site", "--json").stdout)
    assert [(lv["ordinal"], lv["short_name"]) for lv in levels] == [(0, "G")]

    template = onelamp("lamps", "template")
    assert "onelamp lamps import" in template.stderr  # the hint, kept out of the CSV
    csv_file = tmp_path / "lamps.csv"
    csv_file.write_text(template.stdout)
    assert "site: 2 created, 0 updated" in onelamp("lamps", "import", "site", str(csv_file)).stdout

    lamp = {
        "lamp_id": "L-003",
        "level": 0,
        "position": {"x": 7.2, "y": 3.4, "z": 2.8},
        "modulation": {"scheme": "pwm", "frequency_hz": 3000, "duty": 0.5},
    }
    (tmp_path / "lamp.json").write_text(json.dumps(lamp))
    onelamp("lamps", "create", "site", str(tmp_path / "lamp.json"))
    lamps = {
        lp["lamp_id"]: lp for lp in json.loads(onelamp("lamps", "list", "site", "--json").stdout)
    }
    assert sorted(lamps) == ["L-001", "L-002", "L-003"]
    assert lamps["L-002"]["modulation"]["code"] == "0047"  # the ITF code keeps its zeros
    table = onelamp("lamps", "list", "site").stdout
    assert "pwm 2000" in table and "itf 0047" in table

    out = onelamp(
        "georeference", "set", "site", "--lat", "52.0", "--lon", "4.0", "--rotation", "30"
    ).stdout
    assert "set (origin)" in out
    tested = json.loads(
        onelamp(
            "georeference", "test", "site", "--local", "0,0,0", "--wgs84", "52.0,4.0", "--json"
        ).stdout
    )
    origin = tested["local_to_wgs84"][0]["wgs84"]
    assert (origin["lat"], origin["lon"], origin["alt"]) == pytest.approx(
        (52.0, 4.0, 0.0), abs=1e-6
    )
    back = tested["wgs84_to_local"][0]["local"]
    assert [back[k] for k in "xyz"] == pytest.approx([0.0, 0.0, 0.0], abs=1e-6)
    # +y points 30° east of north: 10 m along +y is 5 m east, 8.66 m north.
    ten_y = json.loads(onelamp("georeference", "test", "site", "--local", "0,10", "--json").stdout)[
        "local_to_wgs84"
    ][0]["wgs84"]
    east = (ten_y["lon"] - 4.0) * math.cos(math.radians(52.0))
    bearing = math.degrees(math.atan2(east, ten_y["lat"] - 52.0))
    assert bearing == pytest.approx(30.0, abs=0.5)  # a sphere's degrees: within 0.5°
    assert "round trip" in onelamp("georeference", "test", "site", "--local", "1,2,3").stdout


def test_a_georeference_fitted_from_control_points(onelamp: Installer, tmp_path: Path) -> None:
    onelamp("buildings", "create", "hall", "--name", "Hall")
    onelamp("georeference", "set", "hall", "--lat", "52.0", "--lon", "4.0")
    # Control points read off the first georeference, then fitted: the same frame again.
    corners = ["0,0,0", "30,0,0", "0,20,0", "30,20,3"]
    args = [a for c in corners for a in ("--local", c)]
    tested = json.loads(onelamp("georeference", "test", "hall", *args, "--json").stdout)
    points = [{"local": r["local"], "wgs84": r["wgs84"]} for r in tested["local_to_wgs84"]]
    (tmp_path / "points.json").write_text(json.dumps(points))
    out = onelamp(
        "georeference", "set", "hall", "--control-points", str(tmp_path / "points.json")
    ).stdout
    assert "set (control-points)" in out and "rms" in out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("georeference", "set", "x"), "give --lat and --lon"),
        (("georeference", "set", "x", "--lat", "1", "--lon", "2", "--control-points", "p.json"),
         "not both"),
        (("georeference", "test", "x"), "give --local"),
        (("georeference", "test", "x", "--local", "1,two,3"), "expected X,Y,Z"),
        (("georeference", "test", "x", "--wgs84", "1,2,3,4"), "expected LAT,LON,ALT"),
    ],
)  # fmt: skip
def test_installer_mistakes_are_one_line_errors(
    onelamp: Installer, args: tuple[str, ...], message: str
) -> None:
    result = onelamp(*args, ok=False)
    assert result.exit_code == 2 and message in result.output
    assert "Traceback" not in result.output


def test_georeference_of_a_missing_building_is_the_service_problem(onelamp: Installer) -> None:
    result = onelamp("georeference", "set", "nowhere", "--lat", "1", "--lon", "2", ok=False)
    assert result.exit_code == 1 and "404" in result.stderr
