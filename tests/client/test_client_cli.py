"""The ``onelamp`` command line, driven by typer's CliRunner against a fake server."""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import httpx
import pytest
import typer
from typer.testing import CliRunner

import client.cli as cli
from client import OneLampClient
from tests.support.answers import import_report, locate_answer

FIX = locate_answer({"x": 0.5, "y": 0.25, "z": 0.0}, "rss-aoa")
KEY = {
    "key_id": "key-1",
    "name": "app",
    "scopes": ["locate", "survey"],
    "created_at": "2026-01-01T00:00:00Z",
    "revoked_at": None,
}
REPORT = import_report([{"row": 1, "lamp_id": "L-1", "status": "created"}], created=1)


class Harness:
    """Runs the CLI with a client factory that talks to the fake server."""

    def __init__(self, fake) -> None:
        self.fake = fake
        self.opened: list[tuple[str, str | None]] = []
        self.runner = CliRunner()

    def factory(self, url: str, key: str | None) -> OneLampClient:
        self.opened.append((url, key))
        return OneLampClient(url, key, transport=httpx.MockTransport(self.fake), max_retries=0)

    def __call__(self, *args: str, env: dict[str, str] | None = None, stdin: str | None = None):
        base_env = {"ONELAMP_URL": None, "ONELAMP_API_KEY": None, "ONELAMP_ADMIN_KEY": None}
        return self.runner.invoke(
            cli.app, list(args), obj=self.factory, env={**base_env, **(env or {})}, input=stdin
        )


@pytest.fixture
def run(fake) -> Harness:
    return Harness(fake)


def test_global_options_configure_the_client(run, fake) -> None:
    fake.reply(200, {"items": [], "total": 0})
    result = run("--server", "http://s.test:9000", "--key", "k-1", "buildings", "list")
    assert result.exit_code == 0, result.output
    assert run.opened == [("http://s.test:9000", "k-1")]
    assert str(fake.last.url).startswith("http://s.test:9000/v1/buildings")
    assert fake.last.headers["X-API-Key"] == "k-1"


def test_environment_defaults_and_admin_key_fallback(run, fake) -> None:
    fake.reply(200, {"items": [], "total": 0})
    assert run("cameras", "list").exit_code == 0
    assert run.opened[-1] == (cli.DEFAULT_SERVER_URL, None)
    run("cameras", "list", env={"ONELAMP_URL": "http://env.test", "ONELAMP_ADMIN_KEY": "admin-k"})
    assert run.opened[-1] == ("http://env.test", "admin-k")
    run("cameras", "list", env={"ONELAMP_API_KEY": "api-k", "ONELAMP_ADMIN_KEY": "admin-k"})
    assert run.opened[-1] == (cli.DEFAULT_SERVER_URL, "api-k")


def test_buildings_list_table_and_json(run, fake) -> None:
    buildings = {
        "items": [{"building_id": "lab", "name": "The Lab", "lamp_db_version": "v3"}],
        "total": 1,
    }
    fake.reply(200, buildings)
    table = run("buildings", "list")
    assert table.exit_code == 0 and "lab" in table.stdout and "The Lab" in table.stdout
    as_json = run("buildings", "list", "--json")
    assert json.loads(as_json.stdout)[0]["building_id"] == "lab"


def test_cameras_list_walks_all_pages(run, fake) -> None:
    camera = {
        "camera_id": "cam-a",
        "width": 4160,
        "height": 3120,
        "fx": 1,
        "fy": 1,
        "cx": 0,
        "cy": 0,
    }
    fake.reply(200, {"items": [camera], "total": 2})
    fake.reply(200, {"items": [{**camera, "camera_id": "cam-b"}], "total": 2})
    result = run("cameras", "list", "--json")
    assert [c["camera_id"] for c in json.loads(result.stdout)] == ["cam-a", "cam-b"]


def test_keys_create_list_revoke(run, fake) -> None:
    fake.reply(201, {**KEY, "secret": "sk-once"})
    created = run("keys", "create", "app", "--scope", "locate", "-s", "survey")
    assert created.exit_code == 0, created.output
    assert json.loads(fake.last.content) == {"name": "app", "scopes": ["locate", "survey"]}
    assert json.loads(created.stdout)["secret"] == "sk-once"
    assert "never shows it again" in created.stderr

    assert run("keys", "create", "app", "--scope", "root").exit_code == 2  # not a scope

    fake.reply(200, {"items": [KEY], "total": 1})
    listed = run("keys", "list")
    assert "key-1" in listed.stdout and "locate,survey" in listed.stdout

    fake.reply(204)
    revoked = run("keys", "revoke", "key-1")
    assert revoked.exit_code == 0 and "revoked key-1" in revoked.stdout
    assert (fake.last.method, fake.last.url.path) == ("DELETE", "/v1/keys/key-1")


def test_import_lamps_json_and_csv(run, fake, tmp_path: Path, pwm_lamp) -> None:
    fake.reply(200, REPORT)
    lamps_json = tmp_path / "lamps.json"
    lamps_json.write_text(json.dumps([pwm_lamp]))
    result = run("import-lamps", "lab", str(lamps_json), "--mode", "upsert")
    assert result.exit_code == 0, result.output
    assert "lab: 1 created, 0 updated" in result.stdout
    assert fake.last.url.path == "/v1/buildings/lab/lamps:import"
    assert fake.last.url.params["mode"] == "upsert"
    assert json.loads(fake.last.content) == [pwm_lamp]

    lamps_csv = tmp_path / "lamps.csv"
    lamps_csv.write_text("lamp_id,level,x,y,z\nL-1,0,0,0,2\n")
    assert run("import-lamps", "lab", str(lamps_csv)).exit_code == 0
    assert fake.last.headers["Content-Type"] == "text/csv"
    assert fake.last.url.params["mode"] == "create"


def test_import_lamps_refuses_other_files(run, tmp_path: Path) -> None:
    other = tmp_path / "lamps.txt"
    other.write_text("")
    assert run("import-lamps", "lab", str(other)).exit_code == 2
    assert run("import-lamps", "lab", str(tmp_path / "missing.json")).exit_code == 2


def test_import_rejected_prints_the_bad_rows(run, fake, tmp_path: Path, pwm_lamp) -> None:
    fake.problem(
        422,
        "import-rejected",
        rows=[
            {"row": 1, "lamp_id": "L-1", "status": "ok"},
            {
                "row": 2,
                "lamp_id": "L-2",
                "status": "error",
                "errors": [{"loc": ["duty"], "msg": "must be < 1"}],
            },
        ],
    )
    lamps = tmp_path / "lamps.json"
    lamps.write_text(json.dumps([pwm_lamp, pwm_lamp]))
    result = run("import-lamps", "lab", str(lamps))
    assert result.exit_code == 1
    assert "title of import-rejected" in result.stderr
    assert "row 2 (L-2): duty: must be < 1" in result.stderr
    assert "row 1" not in result.stderr


def test_locate_prints_the_response_json(run, fake, tmp_path: Path) -> None:
    request = {
        "building_id": "lab",
        "camera_id": "c",
        "observations": [{"lamp_id": "L-1", "center_px": [1, 2]}],
    }
    request_file = tmp_path / "request.json"
    request_file.write_text(json.dumps(request))
    fake.reply(200, FIX)
    result = run("locate", str(request_file))
    assert result.exit_code == 0, result.output
    assert json.loads(fake.last.content) == request
    printed = json.loads(result.stdout)
    assert printed["position"]["x"] == 0.5 and printed["algorithm"] == "rss-aoa"

    from_stdin = run("locate", "-", stdin=json.dumps(request))
    assert json.loads(from_stdin.stdout)["position"]["y"] == 0.25


def test_locate_with_an_image_uses_the_frame_endpoint(run, fake, tmp_path: Path) -> None:
    meta = tmp_path / "meta.json"
    meta.write_text(json.dumps({"building_id": "lab", "camera_id": "c"}))
    frame = tmp_path / "frame.jpg"
    frame.write_bytes(b"\xff\xd8\xff\xe0")
    fake.reply(200, FIX)
    result = run("locate", str(meta), "--image", str(frame))
    assert result.exit_code == 0, result.output
    assert fake.last.url.path == "/v1/locate/frame"
    # The client's default: the frame as the body, the meta in its header.
    assert fake.last.headers["Content-Type"] == "image/jpeg"
    assert fake.last.content == b"\xff\xd8\xff\xe0"
    assert json.loads(fake.last.headers["X-Frame-Meta"]) == {"building_id": "lab", "camera_id": "c"}


def test_locate_rejects_a_file_that_is_not_json(run, tmp_path: Path) -> None:
    bad = tmp_path / "request.json"
    bad.write_text("{nope")
    result = run("locate", str(bad))
    assert result.exit_code == 2 and "not JSON" in result.output


def test_api_errors_print_title_detail_and_exit_1(run, fake, tmp_path: Path) -> None:
    fake.problem(
        404,
        "unknown-lamp",
        request_id="req-42",
        errors=[{"loc": ["body", "observations", 0], "msg": "no lamp with code 47"}],
    )
    request = tmp_path / "r.json"
    request.write_text("{}")
    result = run("locate", str(request))
    assert result.exit_code == 1
    assert "error: 404 title of unknown-lamp" in result.stderr
    assert "detail of unknown-lamp" in result.stderr
    assert "body.observations.0: no lamp with code 47" in result.stderr
    assert "request id: req-42" in result.stderr
    assert result.stdout == ""


def test_validation_errors_are_printed_once(run, fake, tmp_path: Path) -> None:
    # As the server words it: the detail is the first field error and a count of the rest.
    errors = [
        {"loc": ["body", "building_id"], "msg": "Field required", "type": "missing"},
        {"loc": ["body", "observations"], "msg": "Field required", "type": "missing"},
    ]
    fake.problem(
        422,
        "validation-error",
        errors=errors,
        detail="body.building_id: Field required (and 1 more)",
    )
    request = tmp_path / "r.json"
    request.write_text("{}")
    result = run("locate", str(request))
    assert result.exit_code == 1
    assert result.stderr.count("building_id") == 1, result.stderr
    assert result.stderr.count("body.observations: Field required") == 1, result.stderr


def test_transport_errors_exit_1(run, fake) -> None:
    fake.fail(httpx.ConnectError("connection refused"))
    result = run("buildings", "list")
    assert result.exit_code == 1 and "connection refused" in result.stderr


def test_serve_runs_the_server_module_with_the_options(run, monkeypatch) -> None:
    calls: list[list[str]] = []
    monkeypatch.setattr(cli, "run_server", lambda argv: calls.append(list(argv)) or 3)
    result = run(
        "serve", "--host", "0.0.0.0", "--port", "9001", "--no-demo",
        "--data-dir", "/tmp/onelamp", "--workers", "2", "--log-level", "debug",
    )  # fmt: skip
    assert result.exit_code == 3
    server = [sys.executable, "-m", "server", "serve"]
    assert calls == [
        [*server, "--host", "0.0.0.0", "--port", "9001", "--no-demo",
         "--data-dir", "/tmp/onelamp", "--workers", "2", "--log-level", "debug"]
    ]  # fmt: skip
    run("serve")
    assert calls[-1] == [
        sys.executable,
        "-m",
        "server",
        "serve",
        "--host",
        "127.0.0.1",
        "--port",
        "8000",
    ]


@pytest.mark.parametrize(
    ("argv", "extra", "absent"),
    [
        (["serve"], "server", "fastapi"),
        (["simulate", "chen2024", "--out", "x"], "lab", "matplotlib"),
        (["eval", "."], "lab", "cv2"),
    ],
)
def test_a_command_of_a_missing_extra_says_which_in_one_line(
    run, monkeypatch, argv, extra, absent
) -> None:
    import client._extras as extras

    real = extras.importlib.util.find_spec
    monkeypatch.setattr(
        extras.importlib.util, "find_spec", lambda name: None if name == absent else real(name)
    )
    monkeypatch.setattr(cli, "run_server", lambda argv: pytest.fail("the server was started"))
    result = run(*argv)
    assert result.exit_code == 1, result.output
    lines = result.stderr.strip().splitlines()
    assert lines == [
        f"onelamp {argv[0]} needs the '{extra}' extra ({absent} not installed): "
        f"pip install 'onelamp[{extra}]'"
    ]


def test_run_server_replaces_the_process_on_posix(monkeypatch) -> None:
    # So that SIGTERM or SIGKILL on `onelamp serve` reaches the server, never orphaning it.
    class Replaced(Exception):
        pass

    def fake_execv(path: str, args: list[str]) -> None:
        raise Replaced(path, args)

    monkeypatch.setattr(cli, "_REPLACE_PROCESS", True)
    monkeypatch.setattr(cli.os, "execv", fake_execv)
    with pytest.raises(Replaced) as replaced:
        cli.run_server([sys.executable, "-m", "server", "serve"])
    assert replaced.value.args == (sys.executable, [sys.executable, "-m", "server", "serve"])


def test_run_server_elsewhere_waits_for_a_child(monkeypatch) -> None:
    monkeypatch.setattr(cli, "_REPLACE_PROCESS", False)
    assert cli.run_server([sys.executable, "-c", "raise SystemExit(5)"]) == 5


def test_extensions_register_commands(tmp_path: Path, monkeypatch) -> None:
    (tmp_path / "ext_ok").mkdir()
    (tmp_path / "ext_ok" / "__init__.py").write_text("")
    (tmp_path / "ext_ok" / "cli.py").write_text(
        "import typer\n"
        "def register(app: typer.Typer) -> None:\n"
        "    @app.command('simulate')\n"
        "    def simulate() -> None:\n"
        "        typer.echo('simulated')\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    app = typer.Typer()
    app.command("noop")(lambda: None)
    cli.register_extensions(app, ["ext_ok.cli"])
    result = CliRunner().invoke(app, ["simulate"])
    assert result.exit_code == 0 and result.stdout == "simulated\n"
    # The extensions ship with the client: one that is not there is a broken install.
    with pytest.raises(ModuleNotFoundError, match="ext_missing"):
        cli.register_extensions(typer.Typer(), ["ext_missing.cli"])


def test_extension_with_a_broken_import_is_an_error(tmp_path: Path, monkeypatch) -> None:
    (tmp_path / "ext_broken").mkdir()
    (tmp_path / "ext_broken" / "__init__.py").write_text("")
    (tmp_path / "ext_broken" / "cli.py").write_text("import no_such_dependency_xyz\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ModuleNotFoundError, match="no_such_dependency_xyz"):
        cli.register_extensions(typer.Typer(), ["ext_broken.cli"])


def test_the_real_extension_slots_are_the_sim_and_evaluate_modules() -> None:
    assert cli.EXTENSION_MODULES == ("client.sim.cli", "client.evaluate.cli")
    names = {c.name for c in cli.app.registered_commands} | {
        g.name for g in cli.app.registered_groups
    }
    assert {"serve", "import-lamps", "locate", "keys", "buildings", "cameras"} <= names


def _command_paths(command, prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    paths = [prefix]
    for name, sub in getattr(command, "commands", {}).items():
        paths += _command_paths(sub, (*prefix, name))
    return paths


def test_help_has_no_type_tags_but_keeps_choices() -> None:
    runner = CliRunner()
    paths = _command_paths(typer.main.get_command(cli.app))
    assert ("georeference", "set") in paths and ("simulate",) in paths  # extensions too
    for path in paths:
        result = runner.invoke(cli.app, [*path, "--help"], env={"COLUMNS": "200"})
        assert result.exit_code == 0, (path, result.output)
        tags = re.findall(r"<(?:str|int|float|bool|path|list\[\w+\])>", result.output)
        assert not tags, (path, tags)
    export = runner.invoke(cli.app, ["survey", "export", "--help"], env={"COLUMNS": "200"})
    assert "<json|csv|geojson>" in export.output and "OUTPUT" in export.output
