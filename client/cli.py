"""The ``onelamp`` command line: run a server, manage a building's data, locate, manage keys.

Global options ``--server`` (env ``ONELAMP_URL``) and ``--key`` (env ``ONELAMP_API_KEY``, else
``ONELAMP_ADMIN_KEY``) configure the client every command uses. API errors print the problem's
title and detail on stderr and exit with status 1; so do the user's own mistakes (a server that
does not answer, a URL that is not one, a missing key or file), in one line that says what to
do, never as a traceback.

Other packages add commands through :func:`register_extensions` (see the marked section at the
end). Their commands get a configured client with :func:`open_client`.

Tests inject a client factory as the root context object::

    CliRunner().invoke(app, ["buildings", "list"], obj=lambda url, key: OneLampClient(...))
"""

import csv
import importlib
import importlib.metadata
import io
import json
import math
import os
import random
import subprocess
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any, TypeVar

import httpx
import typer
from pydantic import BaseModel
from rich.console import Console
from rich.table import Table
from typer.core import TyperCommand, TyperGroup

from client._client import OneLampClient
from client._extras import require_extra
from client.errors import (
    ApiError,
    AuthenticationError,
    ImportRejectedError,
    OneLampError,
    TransportError,
)
from client.models import Scope

ClientFactory = Callable[[str, str | None], OneLampClient]
T = TypeVar("T", bound=BaseModel)

DEFAULT_SERVER_URL = "http://127.0.0.1:8000"


class ImportMode(StrEnum):
    """How ``import-lamps`` treats a lamp_id that already exists."""

    create = "create"
    upsert = "upsert"


@dataclass(frozen=True)
class CliState:
    """What the root callback resolved: where the server is, which key, how to make a client."""

    server_url: str
    api_key: str | None
    client_factory: ClientFactory


def _version() -> str:
    try:
        return importlib.metadata.version("onelamp")
    except importlib.metadata.PackageNotFoundError:  # a source tree that is not installed
        return "unknown"


def _print_version(value: bool) -> None:
    if value:
        typer.echo(f"onelamp {_version()}")
        raise typer.Exit()


def normalize_server_url(url: str) -> str:
    """The server's base URL as the client wants it: ``http(s)://host[:port][/prefix]``.

    A trailing ``/v1`` (the API's own prefix, which every route adds) is dropped, so the URL
    of the API as a user copies it works too. Raises :class:`typer.BadParameter` for anything
    that is not an http(s) URL with a host.
    """
    text = url.strip().rstrip("/")
    try:
        parsed = httpx.URL(text)
    except httpx.InvalidURL as exc:
        raise typer.BadParameter(f"{url!r} is not a URL ({exc})", param_hint=SERVER_HINT) from exc
    if parsed.scheme not in ("http", "https") or not parsed.host:
        raise typer.BadParameter(
            f"{url!r} is not an http(s) URL with a host, e.g. {DEFAULT_SERVER_URL}",
            param_hint=SERVER_HINT,
        )
    return text[: -len("/v1")] if parsed.path.endswith("/v1") else text


SERVER_HINT = "--server / ONELAMP_URL"


def _root(
    ctx: typer.Context,
    server: Annotated[
        str, typer.Option("--server", envvar="ONELAMP_URL", help="Server base URL.")
    ] = DEFAULT_SERVER_URL,
    key: Annotated[
        str | None,
        typer.Option(
            "--key",
            envvar=["ONELAMP_API_KEY", "ONELAMP_ADMIN_KEY"],
            help="API key (env ONELAMP_API_KEY, else ONELAMP_ADMIN_KEY).",
            show_envvar=False,
        ),
    ] = None,
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_print_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    """OneLamp: single-LED visible-light positioning service and tools."""
    factory = ctx.obj if callable(ctx.obj) else OneLampClient
    ctx.obj = CliState(server_url=server, api_key=key, client_factory=factory)


def _error_console() -> Console:
    return Console(stderr=True, highlight=False, soft_wrap=True)


def _transport_message(error: TransportError, server_url: str | None) -> str:
    """One line for a request that got no answer: what happened and what to do."""
    cause = error.cause
    where = server_url or "the server"
    if isinstance(cause, httpx.ConnectError):
        # "[Errno 111] Connection refused" -> "connection refused"
        why = str(cause).split("] ", 1)[-1].strip().lower() or "connection failed"
        return (
            f"cannot reach {where}: {why}; is 'onelamp serve' running? set --server or ONELAMP_URL"
        )
    if isinstance(cause, httpx.TimeoutException):
        return f"{where} did not answer in time ({type(cause).__name__}); try again later"
    return f"no answer from {where}: {cause!r}" if cause is not None else str(error)


def report_error(error: OneLampError, state: CliState | None = None) -> None:
    """Print an error the way every command does: title, detail, field errors, request id.

    With the command's ``state``, a 401 says whether a key was given at all and how to give
    one, and an unreachable server names the URL that was tried.
    """
    console = _error_console()
    if isinstance(error, TransportError):
        message = _transport_message(error, state.server_url if state else None)
        console.print(
            message if message.startswith("error:") else f"error: {message}", markup=False
        )
        return
    if not isinstance(error, ApiError):
        console.print(f"error: {error}", markup=False)
        return
    console.print(f"error: {error.status} {error.title}", markup=False)
    fields = [f"{'.'.join(str(part) for part in e.loc) or '(body)'}: {e.msg}" for e in error.errors]
    # A validation problem's detail is its first field error ("body.x: ... (and 2 more)"):
    # the field lines below say it, so each error is printed once.
    if error.detail and not (fields and error.detail.startswith(fields[0])):
        console.print(f"  {error.detail}", markup=False)
    for line in fields:
        console.print(f"  {line}", markup=False)
    if isinstance(error, ImportRejectedError):
        for row in error.error_rows:
            reasons = "; ".join(
                f"{'.'.join(map(str, e.loc)) or 'row'}: {e.msg}" for e in row.errors
            )
            console.print(f"  row {row.row} ({row.lamp_id or '?'}): {reasons}", markup=False)
    if error.request_id:
        console.print(f"  request id: {error.request_id}", markup=False)
    if isinstance(error, AuthenticationError) and state is not None:
        if state.api_key is None:
            hint = "no API key was given: pass --key KEY or set ONELAMP_API_KEY"
        else:
            hint = "the key given with --key or ONELAMP_API_KEY was refused"
        console.print(f"  {hint} ('onelamp admin-key' prints the admin key)", markup=False)


@contextmanager
def open_client(ctx: typer.Context) -> Iterator[OneLampClient]:
    """A client configured by the global options; API errors end the command with status 1."""
    state = ctx.find_object(CliState)
    if state is None:  # a command invoked without the root callback (should not happen)
        state = CliState(DEFAULT_SERVER_URL, None, OneLampClient)
    state = replace(state, server_url=normalize_server_url(state.server_url))
    try:
        with state.client_factory(state.server_url, state.api_key) as onelamp:
            yield onelamp
    except OneLampError as error:
        report_error(error, state)
        raise typer.Exit(1) from error


def _echo_json(data: Any) -> None:
    if isinstance(data, BaseModel):
        data = data.model_dump(mode="json")
    typer.echo(json.dumps(data, indent=2, ensure_ascii=False))


def _print_table(title: str, columns: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
    table = Table(title=title)
    for column in columns:
        table.add_column(column)
    for row in rows:
        table.add_row(*("" if cell is None else str(cell) for cell in row))
    Console(highlight=False).print(table)


def _read_json(path: Path) -> Any:
    try:
        text = sys.stdin.read() if str(path) == "-" else path.read_text(encoding="utf-8")
    except OSError as exc:
        raise typer.BadParameter(f"{path}: {exc.strerror or exc}") from exc
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise typer.BadParameter(f"{path}: not JSON ({exc})") from exc


JsonFlag = Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")]


# --- serve ------------------------------------------------------------------------------------


# Where the OS can replace a process image, `onelamp serve` becomes the server process.
_REPLACE_PROCESS = os.name == "posix"


def run_server(argv: Sequence[str]) -> int:
    """Run the server command line ``argv`` and return its exit status.

    On POSIX the server *replaces* this process (``exec``), so signals from a terminal, a test
    harness, ``docker stop`` or systemd reach the server itself. A wrapper that waited for a
    child instead would, when sent SIGTERM or SIGKILL, die and leave the server running.
    Elsewhere the server runs as a child process and this call waits for it.
    """
    if _REPLACE_PROCESS:
        sys.stdout.flush()
        sys.stderr.flush()
        os.execv(argv[0], list(argv))  # does not return
    return subprocess.call(list(argv))


def serve(
    ctx: typer.Context,
    host: Annotated[str, typer.Option(help="Interface to listen on.")] = "127.0.0.1",
    port: Annotated[int, typer.Option(help="TCP port.")] = 8000,
    demo: Annotated[bool, typer.Option("--demo/--no-demo", help="Seed the demo building.")] = True,
    data_dir: Annotated[Path | None, typer.Option(help="Directory for the SQLite file.")] = None,
    workers: Annotated[int | None, typer.Option(help="Worker processes.")] = None,
) -> None:
    """Run the OneLamp server (python -m server serve); extra options are passed through."""
    require_extra("server", "onelamp serve")
    # A separate program, not an import: the client never imports the server package.
    argv = [sys.executable, "-m", "server", "serve", "--host", host, "--port", str(port)]
    if not demo:
        argv.append("--no-demo")
    if data_dir is not None:
        argv += ["--data-dir", str(data_dir)]
    if workers is not None:
        argv += ["--workers", str(workers)]
    raise typer.Exit(run_server([*argv, *ctx.args]))


def admin_key(
    data_dir: Annotated[
        Path | None,
        typer.Option(help="The server's data directory (default: ONELAMP_DATA_DIR, else data)."),
    ] = None,
) -> None:
    """Print the admin key: ONELAMP_ADMIN_KEY, else the one 'onelamp serve' stored (made now if
    there is none yet)."""
    argv = [sys.executable, "-m", "server", "admin-key"]
    if data_dir is not None:
        argv += ["--data-dir", str(data_dir)]
    # A child process, not exec: the command is short and its status is this one's.
    raise typer.Exit(subprocess.call(argv))


# --- data -------------------------------------------------------------------------------------


def import_lamps(
    ctx: typer.Context,
    building: Annotated[str, typer.Argument(help="Building id.")],
    file: Annotated[
        Path, typer.Argument(exists=True, dir_okay=False, help="Lamps as .json or .csv.")
    ],
    mode: Annotated[
        ImportMode,
        typer.Option(help="create: an existing lamp_id is an error; upsert: replace it."),
    ] = ImportMode.create,
) -> None:
    """Bulk-import lamps into a building (all or nothing)."""
    if file.suffix.lower() not in (".json", ".csv"):
        raise typer.BadParameter("expected a .json or .csv file", param_hint="FILE")
    with open_client(ctx) as onelamp:
        report = onelamp.import_lamps(building, file, mode=mode.value)
    typer.echo(f"{building}: {report.created} created, {report.updated} updated")


def locate(
    ctx: typer.Context,
    request: Annotated[
        Path, typer.Argument(help="Locate request JSON (the frame's meta with --image); - = stdin.")
    ],
    image: Annotated[
        Path | None,
        typer.Option(exists=True, dir_okay=False, help="Send this frame to /v1/locate/frame."),
    ] = None,
) -> None:
    """Locate from features (POST /v1/locate) or a frame (--image); prints the response JSON."""
    body = _read_json(request)
    with open_client(ctx) as onelamp:
        fix = onelamp.locate(body) if image is None else onelamp.locate_frame(image, body)
    _echo_json(fix)


def _show(
    items: Sequence[T],
    as_json: bool,
    title: str,
    columns: Sequence[str],
    row: Callable[[T], Sequence[Any]],
) -> None:
    """A listing as JSON (every field) or as a table (the columns that identify an item)."""
    if as_json:
        _echo_json([item.model_dump(mode="json") for item in items])
    else:
        _print_table(title, columns, [row(item) for item in items])


def list_buildings(ctx: typer.Context, as_json: JsonFlag = False) -> None:
    """List buildings."""
    with open_client(ctx) as onelamp:
        buildings = list(onelamp.iter_buildings())
    _show(
        buildings,
        as_json,
        "Buildings",
        ("building_id", "name", "lamp_db_version"),
        lambda b: (b.building_id, b.name, b.lamp_db_version),
    )


def list_cameras(ctx: typer.Context, as_json: JsonFlag = False) -> None:
    """List camera profiles."""
    with open_client(ctx) as onelamp:
        cameras = list(onelamp.iter_cameras())
    _show(
        cameras,
        as_json,
        "Cameras",
        ("camera_id", "size", "fx", "fy", "rolling", "row_time_s"),
        lambda c: (c.camera_id, f"{c.width}×{c.height}", c.fx, c.fy, c.rolling_axis, c.row_time_s),
    )


# --- the installer's workflow: buildings, levels, lamps, georeference -----------------------


def create_building(
    ctx: typer.Context,
    building: Annotated[str, typer.Argument(help="Building id (letters, digits, - and _).")],
    name: Annotated[str, typer.Option("--name", help="A readable name.")],
) -> None:
    """Create a building (POST /v1/buildings)."""
    with open_client(ctx) as onelamp:
        created = onelamp.create_building(building, name)
    typer.echo(f"created building {created.building_id} ({created.name})")


def list_levels(
    ctx: typer.Context,
    building: Annotated[str, typer.Argument(help="Building id.")],
    as_json: JsonFlag = False,
) -> None:
    """List a building's levels."""
    with open_client(ctx) as onelamp:
        levels = list(onelamp.iter_levels(building))
    _show(
        levels,
        as_json,
        f"Levels of {building}",
        ("ordinal", "short_name", "elevation_m"),
        lambda lv: (lv.ordinal, lv.short_name, lv.elevation_m),
    )


def create_level(
    ctx: typer.Context,
    building: Annotated[str, typer.Argument(help="Building id.")],
    ordinal: Annotated[int, typer.Argument(help="0 for the ground floor, negative below it.")],
    short_name: Annotated[str, typer.Option("--name", help="Short name, e.g. G or B1.")],
    elevation: Annotated[
        float, typer.Option("--elevation", help="Floor height in the building frame, metres.")
    ] = 0.0,
) -> None:
    """Add a level to a building."""
    with open_client(ctx) as onelamp:
        level = onelamp.create_level(building, ordinal, short_name, elevation)
    typer.echo(f"created level {level.ordinal} ({level.short_name}) of {building}")


def list_lamps(
    ctx: typer.Context,
    building: Annotated[str, typer.Argument(help="Building id.")],
    as_json: JsonFlag = False,
) -> None:
    """List a building's lamps."""
    with open_client(ctx) as onelamp:
        lamps = list(onelamp.iter_lamps(building))
    _show(
        lamps,
        as_json,
        f"Lamps of {building}",
        ("lamp_id", "level", "x", "y", "z", "signal"),
        lambda lamp: (
            lamp.lamp_id,
            lamp.level,
            lamp.position.x,
            lamp.position.y,
            lamp.position.z,
            _signal_text(lamp.modulation.model_dump(mode="json", exclude_none=True)),
        ),
    )


def _signal_text(modulation: dict[str, Any]) -> str:
    if modulation.get("scheme") == "pwm":
        return f"pwm {modulation.get('frequency_hz')} Hz"
    if modulation.get("scheme") == "itf":
        return f"itf {modulation.get('code')}"
    return str(modulation.get("scheme"))


def create_lamp(
    ctx: typer.Context,
    building: Annotated[str, typer.Argument(help="Building id.")],
    lamp: Annotated[Path, typer.Argument(help="One lamp body as JSON; - = stdin.")],
) -> None:
    """Add one lamp from a JSON body (the fields of a row of 'onelamp lamps template')."""
    body = _read_json(lamp)
    if not isinstance(body, dict):
        raise typer.BadParameter(f"{lamp}: one lamp is a JSON object", param_hint="LAMP")
    with open_client(ctx) as onelamp:
        created = onelamp.create_lamp(building, body)
    typer.echo(f"created lamp {created.lamp_id} in {building}")


# The columns of a CSV lamp import (docs/api.md#lamps), with one example of each signal
# scheme; the two rows import as they are into a building with level 0.
LAMP_CSV_COLUMNS = (
    "lamp_id",
    "level",
    "x",
    "y",
    "z",
    "diameter_m",
    "normal_x",
    "normal_y",
    "normal_z",
    "lambertian_order",
    "half_power_semi_angle_deg",
    "optical_power_w",
    "scheme",
    "frequency_hz",
    "duty",
    "code",
    "unit_hz",
    "wide_ratio",
    "quiet_units",
    "beacon_dx",
    "beacon_dy",
    "beacon_diameter_m",
    "rss_form",
    "rss_c",
    "rss_a",
    "rss_lambertian_order",
    "rss_receiver_exponent",
    "position_sigma_m",
    "surveyed_by",
    "surveyed_at",
)
LAMP_CSV_EXAMPLES = (
    {
        "lamp_id": "L-001",
        "level": "0",
        "x": "1.20",
        "y": "3.40",
        "z": "2.80",
        "diameter_m": "0.174",
        "lambertian_order": "1",
        "scheme": "pwm",
        "frequency_hz": "2000",
        "duty": "0.5",
        "position_sigma_m": "0.01",
        "surveyed_by": "installer",
        "surveyed_at": "2026-01-15T10:00:00Z",
    },
    {
        "lamp_id": "L-002",
        "level": "0",
        "x": "4.20",
        "y": "3.40",
        "z": "2.80",
        "diameter_m": "0.14",
        "lambertian_order": "1",
        "scheme": "itf",
        "code": "0047",
        "unit_hz": "20000",
        "wide_ratio": "3",
        "quiet_units": "10",
        "beacon_dx": "0.085",
        "beacon_dy": "0",
        "beacon_diameter_m": "0.012",
        "rss_form": "electrical",
        "rss_c": "7.6e-05",
        "rss_lambertian_order": "1",
    },
)


def lamp_csv_template() -> str:
    """The CSV a lamp import takes: the header and one example row per signal scheme."""
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=LAMP_CSV_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(LAMP_CSV_EXAMPLES)
    return out.getvalue()


def lamps_template() -> None:
    """Print a CSV lamp template (header and two example rows) for 'onelamp lamps import'."""
    sys.stdout.write(lamp_csv_template())
    _error_console().print(
        "Replace the example rows with your lamps (one row each; the level must exist, "
        "'onelamp levels create'), then: onelamp lamps import BUILDING lamps.csv",
        markup=False,
    )


def _point(text: str, names: Sequence[str]) -> dict[str, float]:
    """``"1.5,2,0"`` as ``{"x": 1.5, "y": 2.0, "z": 0.0}`` (the third value optional: 0)."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) == len(names) - 1:
        parts.append("0")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != len(names) or not all(math.isfinite(v) for v in values):
        raise typer.BadParameter(f"{text!r}: expected {','.join(n.upper() for n in names)}")
    return dict(zip(names, values, strict=True))


def set_georeference(
    ctx: typer.Context,
    building: Annotated[str, typer.Argument(help="Building id.")],
    lat: Annotated[
        float | None, typer.Option(help="Latitude of the frame's origin, degrees.")
    ] = None,
    lon: Annotated[float | None, typer.Option(help="Longitude of the origin, degrees.")] = None,
    alt: Annotated[float, typer.Option(help="Origin's height above the WGS84 ellipsoid, m.")] = 0.0,
    rotation: Annotated[
        float, typer.Option(help="Bearing of the building's +y axis, clockwise from north.")
    ] = 0.0,
    control_points: Annotated[
        Path | None,
        typer.Option(
            help='JSON list of {"local": {x, y, z}, "wgs84": {lat, lon, alt}} (three or more) '
            "to fit origin and rotation from, instead of --lat/--lon."
        ),
    ] = None,
) -> None:
    """Set where the building sits on the Earth (origin and rotation, or control points)."""
    if control_points is not None:
        if lat is not None or lon is not None:
            raise typer.BadParameter("give --control-points or --lat/--lon, not both")
        body: dict[str, Any] = {"control_points": _read_json(control_points)}
    elif lat is None or lon is None:
        raise typer.BadParameter("give --lat and --lon, or --control-points FILE")
    else:
        body = {"origin_lat": lat, "origin_lon": lon, "origin_alt_m": alt, "rotation_deg": rotation}
    with open_client(ctx) as onelamp:
        # Read the building's ETag first: the write is refused if someone changed it since.
        etag = onelamp.get_building(building).etag or "*"
        result = onelamp.set_georeference(building, body, if_match=etag)
    typer.echo(f"georeference of {building} set ({result.method})")
    if result.rms_m is not None:
        typer.echo(f"control point residuals: rms {result.rms_m:.3f} m, max {result.max_m:.3f} m")


def try_georeference(
    ctx: typer.Context,
    building: Annotated[str, typer.Argument(help="Building id.")],
    local: Annotated[
        list[str] | None, typer.Option("--local", help="X,Y[,Z] in metres; repeatable.")
    ] = None,
    wgs84: Annotated[
        list[str] | None, typer.Option("--wgs84", help="LAT,LON[,ALT]; repeatable.")
    ] = None,
    as_json: JsonFlag = False,
) -> None:
    """Convert points with the building's georeference: local to WGS84 and WGS84 to local."""
    if not local and not wgs84:
        raise typer.BadParameter("give --local X,Y,Z and/or --wgs84 LAT,LON,ALT")
    points = [_point(p, ("x", "y", "z")) for p in local or []]
    geodetic = [_point(p, ("lat", "lon", "alt")) for p in wgs84 or []]
    with open_client(ctx) as onelamp:
        result = onelamp.try_georeference(building, local=points, wgs84=geodetic)
    if as_json:
        _echo_json(result)
        return
    geo = ("lat", "lon", "alt")
    rows = [
        (_xyz(r.local, "xyz"), _xyz(r.wgs84.model_dump(), geo), r.round_trip_m)
        for r in result.local_to_wgs84
    ] + [
        (_xyz(b.local, "xyz"), _xyz(b.wgs84.model_dump(), geo), b.round_trip_m)
        for b in result.wgs84_to_local
    ]
    _print_table(
        f"Georeference of {building}",
        ("local x, y, z (m)", "lat, lon, alt", "round trip (m)"),
        rows,
    )


def _xyz(point: dict[str, float], names: Sequence[str]) -> str:
    return ", ".join(f"{point[n]:.9g}" for n in names)


# --- keys -------------------------------------------------------------------------------------


def create_key(
    ctx: typer.Context,
    name: Annotated[str, typer.Argument(help="What the key is for, e.g. the app's name.")],
    scope: Annotated[
        list[Scope], typer.Option("--scope", "-s", help="Repeat for several scopes.")
    ] = [Scope.locate],  # noqa: B006 - typer reads the default, nothing mutates it
) -> None:
    """Issue an API key; prints it as JSON, with the secret shown this once."""
    with open_client(ctx) as onelamp:
        created = onelamp.create_key(name, [s.value for s in scope])
    _echo_json(created)
    _error_console().print("Store the secret now: the server never shows it again.")


def list_keys(ctx: typer.Context, as_json: JsonFlag = False) -> None:
    """List API keys (no secrets)."""
    with open_client(ctx) as onelamp:
        keys = list(onelamp.iter_keys())
    _show(
        keys,
        as_json,
        "API keys",
        ("key_id", "name", "scopes", "created_at", "revoked_at"),
        lambda k: (k.key_id, k.name, ",".join(k.scopes), k.created_at, k.revoked_at),
    )


def revoke_key(
    ctx: typer.Context, key_id: Annotated[str, typer.Argument(help="The key's key_id.")]
) -> None:
    """Revoke an API key."""
    with open_client(ctx) as onelamp:
        onelamp.revoke_key(key_id)
    typer.echo(f"revoked {key_id}")


# --- survey, rss, camera ---------------------------------------------------------------------


class ExportFormat(StrEnum):
    json = "json"
    csv = "csv"
    geojson = "geojson"


class Crs(StrEnum):
    local = "local"
    wgs84 = "wgs84"


class RssForm(StrEnum):
    optical = "optical"
    electrical = "electrical"


class Pattern(StrEnum):
    chessboard = "chessboard"
    charuco = "charuco"


def survey_check(
    ctx: typer.Context,
    building: Annotated[str, typer.Argument(help="Building id.")],
    receiver_height: Annotated[
        float | None, typer.Option(help="Camera height above each floor, metres (default 1).")
    ] = None,
    footprint_margin: Annotated[
        float | None, typer.Option(help="Metres a lamp may lie beyond its level's others.")
    ] = None,
    as_json: JsonFlag = False,
) -> None:
    """Check a building's lamp survey; exits 1 when it has error-level issues."""
    with open_client(ctx) as onelamp:
        report = onelamp.check_survey(
            building, receiver_height_m=receiver_height, footprint_margin_m=footprint_margin
        )
    if as_json:
        _echo_json(report)
    else:
        rows = [(i.severity, i.kind, ", ".join(i.lamp_ids), i.detail) for i in report.issues]
        _print_table(
            f"Survey of {building}: {report.lamps} lamps, "
            + ", ".join(f"{n} {s}" for s, n in report.counts.items()),
            ("severity", "kind", "lamps", "detail"),
            rows,
        )
    if not report.ok:
        raise typer.Exit(1)


def survey_export(
    ctx: typer.Context,
    building: Annotated[str, typer.Argument(help="Building id.")],
    format: Annotated[ExportFormat, typer.Option("--format", "-f")] = ExportFormat.json,
    crs: Annotated[Crs, typer.Option(help="GeoJSON: building frame or WGS84.")] = Crs.local,
    output: Annotated[
        Path | None, typer.Option("--output", "-o", help="Write here instead of stdout.")
    ] = None,
) -> None:
    """Export a building's lamps (JSON, CSV or GeoJSON; importable with import-lamps)."""
    with open_client(ctx) as onelamp:
        text = onelamp.export_lamps(building, format=format.value, crs=crs.value)
    if output is None:
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
    else:
        output.write_text(text, encoding="utf-8")
        typer.echo(f"wrote {output}", err=True)


# --- rss --------------------------------------------------------------------------------------


def _num(row: dict[str, str], name: str) -> float | None:
    value = (row.get(name) or "").strip()
    return float(value) if value else None


def read_survey_rows(path: Path) -> list[dict[str, Any]]:
    """Survey rows from a .json list (the API's rows) or a .csv with columns ``x, y, z, rss``
    and optionally ``nx, ny, nz`` (photodiode normal) or ``tilt_deg, tilt_azimuth_deg``."""
    if path.suffix.lower() == ".json":
        data = _read_json(path)
        if not isinstance(data, list):
            raise typer.BadParameter(f"{path}: expected a JSON list of rows")
        return data
    if path.suffix.lower() != ".csv":
        raise typer.BadParameter(f"{path}: expected a .json or .csv file")
    rows = []
    with path.open(encoding="utf-8", newline="") as f:
        for i, cells in enumerate(csv.DictReader(f), start=2):
            try:
                x, y, z, rss = (_num(cells, n) for n in ("x", "y", "z", "rss"))
                if None in (x, y, z, rss):
                    raise ValueError("x, y, z and rss are required")
                row: dict[str, Any] = {"position": {"x": x, "y": y, "z": z}, "rss": rss}
                normal = [_num(cells, n) for n in ("nx", "ny", "nz")]
                if any(v is not None for v in normal):
                    row["normal"] = [v or 0.0 for v in normal]
                tilt = _num(cells, "tilt_deg")
                if tilt is not None:
                    azimuth = _num(cells, "tilt_azimuth_deg") or 0.0
                    row["tilt"] = {"angle_deg": tilt, "azimuth_deg": azimuth}
            except ValueError as exc:
                raise typer.BadParameter(f"{path} line {i}: {exc}") from exc
            rows.append(row)
    return rows


def rss_fit(
    ctx: typer.Context,
    building: Annotated[str, typer.Argument(help="Building id.")],
    lamp: Annotated[str, typer.Argument(help="Lamp id.")],
    survey: Annotated[
        Path, typer.Argument(exists=True, dir_okay=False, help="Survey rows, .csv or .json.")
    ],
    form: Annotated[
        RssForm, typer.Option(help="Model form (docs/conventions.md#rss-model-forms).")
    ] = RssForm.optical,
    holdout: Annotated[
        float, typer.Option(min=0.0, max=0.9, help="Fraction of rows held out for validation.")
    ] = 0.0,
    seed: Annotated[int, typer.Option(help="Seed of the held-out split.")] = 0,
    dry_run: Annotated[
        bool, typer.Option("--dry-run", help="Fit and report; store nothing.")
    ] = False,
    as_json: JsonFlag = False,
) -> None:
    """Fit a lamp's RSS model to a photodiode survey and store it on the lamp."""
    rows = read_survey_rows(survey)
    order = list(range(len(rows)))
    random.Random(seed).shuffle(order)
    k = round(holdout * len(rows))
    held = sorted(order[:k])
    fit_rows = [rows[i] for i in sorted(order[k:])]
    with open_client(ctx) as onelamp:
        etag = None if dry_run else onelamp.get_lamp(building, lamp).etag
        report = onelamp.fit_rss_model(
            building,
            lamp,
            fit_rows,
            form=form.value,
            validation_rows=[rows[i] for i in held],
            apply=not dry_run,
            include_rows=as_json,
            if_match=etag,
        )
    if as_json:
        _echo_json(report)
        return
    params = ", ".join(f"{name} = {p.value:.6g}" + (" (fixed)" if p.fixed else "")
                       for name, p in report.parameters.items())  # fmt: skip
    typer.echo(f"{building}/{lamp}: {report.form} model, {params}")
    for note in report.notes:
        typer.echo(f"  note: {note}")
    for name, stats in (("fit", report.fit), ("held-out", report.validation)):
        if stats is not None:
            e = stats.distance_error_m
            typer.echo(
                f"  {name}: {stats.rows} rows, range error median {e.median:.3f} m, "
                f"p90 {e.p90:.3f} m, max {e.max:.3f} m"
            )
    typer.echo("  stored on the lamp" if report.applied else "  dry run: nothing stored")


# --- camera -----------------------------------------------------------------------------------


def camera_calibrate(
    ctx: typer.Context,
    camera: Annotated[str, typer.Argument(help="Camera profile id.")],
    images: Annotated[
        list[Path], typer.Argument(exists=True, dir_okay=False, help="Views of the board.")
    ],
    columns: Annotated[int, typer.Option(help="Inner corners across (ChArUco: squares).")],
    rows: Annotated[int, typer.Option(help="Inner corners down (ChArUco: squares).")],
    square: Annotated[float, typer.Option(help="Square size, metres.")],
    pattern: Annotated[Pattern, typer.Option()] = Pattern.chessboard,
    marker: Annotated[float | None, typer.Option(help="ChArUco marker size, metres.")] = None,
    dictionary: Annotated[str | None, typer.Option(help="ChArUco dictionary.")] = None,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="Calibrate; store nothing.")] = False,
    as_json: JsonFlag = False,
) -> None:
    """Calibrate a camera's intrinsics from checkerboard (or ChArUco) views."""
    meta: dict[str, Any] = {
        "pattern": pattern.value,
        "columns": columns,
        "rows": rows,
        "square_size_m": square,
        "apply": not dry_run,
    }
    if marker is not None:
        meta["marker_size_m"] = marker
    if dictionary is not None:
        meta["dictionary"] = dictionary
    with open_client(ctx) as onelamp:
        etag = None if dry_run else onelamp.get_camera(camera).etag
        result = onelamp.calibrate_camera(camera, images, meta, if_match=etag)
    if as_json:
        _echo_json(result)
        return
    typer.echo(
        f"{camera}: fx {result.fx:.2f}, fy {result.fy:.2f}, cx {result.cx:.2f}, "
        f"cy {result.cy:.2f} px; distortion {json.dumps([round(d, 6) for d in result.distortion])}"
    )
    typer.echo(
        f"  RMS reprojection error {result.reprojection_error_px:.3f} px from "
        f"{result.views_used} of {len(result.views)} views"
    )
    typer.echo("  stored on the profile" if result.applied else "  dry run: nothing stored")


def camera_row_time(
    ctx: typer.Context,
    images: Annotated[
        list[Path], typer.Argument(exists=True, dir_okay=False, help="Frames of PWM lamps.")
    ],
    camera: Annotated[str, typer.Option("--camera", help="Camera profile id.")],
    building: Annotated[
        str | None, typer.Option("--building", help="Building whose PWM lamps are in view.")
    ] = None,
    frequency: Annotated[
        list[float] | None,
        typer.Option("--frequency", help="A lamp frequency in Hz (repeat; instead of --building)."),
    ] = None,
    initial: Annotated[
        float | None,
        typer.Option("--initial-row-time", help="Nominal row time, s (default: the profile's)."),
    ] = None,
    max_error: Annotated[
        float | None, typer.Option(help="Largest relative error of the nominal row time.")
    ] = None,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="Measure; store nothing.")] = False,
    as_json: JsonFlag = False,
) -> None:
    """Measure a camera's rolling-shutter row time from frames of lamps of known frequency."""
    if (building is None) == (not frequency):
        raise typer.BadParameter("give --building or --frequency (one of them)")
    with open_client(ctx) as onelamp:
        etag = None if dry_run else onelamp.get_camera(camera).etag
        result = onelamp.calibrate_row_time(
            camera,
            images,
            building_id=building,
            frequencies_hz=frequency or None,
            initial_row_time_s=initial,
            max_error=max_error,
            apply=not dry_run,
            if_match=etag,
        )
    if as_json:
        _echo_json(result)
        return
    us = 1e6
    typer.echo(
        f"{camera}: row time {result.row_time_s * us:.4f} µs ± {result.standard_error_s * us:.4f}"
        f" µs (1/{1 / result.row_time_s:.0f} s); {result.relative_change:+.2%} from "
        f"{result.initial_row_time_s * us:.4f} µs"
    )
    typer.echo(
        f"  {result.lamps_used} lamps in {result.frames_used} of {len(result.frames)} frames, "
        f"against {', '.join(f'{f:g}' for f in result.frequencies_hz)} Hz"
    )
    for lamp in result.lamps:
        if not lamp.used:
            typer.echo(f"  frame {lamp.frame}: lamp at {lamp.center_px} left out ({lamp.reason})")
    typer.echo("  stored on the profile" if result.applied else "  dry run: nothing stored")


# --- assembly ---------------------------------------------------------------------------------


def _format_without_type_tags(
    command: TyperCommand | TyperGroup, ctx: Any, format_help: Callable[[], None]
) -> None:
    """Help without ``<str>``/``<float>``/``<bool>`` beside each parameter: the help text says
    what a value is. Choices (``<json|csv|geojson>``) are kept: they list what is accepted.

    Typer 0.29 prints a type beside every parameter; this shadows its ``display_type_rich``
    while the help is drawn. Arguments (no ``is_flag``) show their name already: no label."""
    hidden = [
        p
        for p in command.get_params(ctx)
        if not getattr(getattr(p, "type_descriptor", None), "is_choice", False)
    ]
    for param in hidden:
        # A value option shows its name as the placeholder (--lat LAT); a flag or an argument
        # shows nothing more.
        label = None if getattr(param, "is_flag", True) else (param.name or "").upper()
        setattr(param, "display_type_rich", lambda ctx, label=label: label)  # noqa: B010
    try:
        format_help()
    finally:
        for param in hidden:
            delattr(param, "display_type_rich")


class PlainHelpCommand(TyperCommand):
    def format_help(self, ctx: Any, formatter: Any) -> None:
        _format_without_type_tags(
            self, ctx, lambda: super(PlainHelpCommand, self).format_help(ctx, formatter)
        )


class PlainHelpGroup(TyperGroup):
    def format_help(self, ctx: Any, formatter: Any) -> None:
        _format_without_type_tags(
            self, ctx, lambda: super(PlainHelpGroup, self).format_help(ctx, formatter)
        )


def _plain_help(app: typer.Typer) -> None:
    """Give every command and group of ``app`` (extensions' too) the help without type tags."""
    for command in app.registered_commands:
        if command.cls in (None, TyperCommand):  # typer's default, not a command's own
            command.cls = PlainHelpCommand
    for group in app.registered_groups:
        group.cls = PlainHelpGroup
        if group.typer_instance is not None:
            _plain_help(group.typer_instance)


def build_app() -> typer.Typer:
    """The ``onelamp`` application, with the extension commands registered."""
    app = typer.Typer(
        name="onelamp", no_args_is_help=True, add_completion=False, cls=PlainHelpGroup
    )
    app.callback()(_root)
    passthrough = {"allow_extra_args": True, "ignore_unknown_options": True}
    app.command("serve", context_settings=passthrough)(serve)
    app.command("admin-key")(admin_key)
    app.command("import-lamps")(import_lamps)
    app.command("locate")(locate)

    buildings = typer.Typer(help="Buildings.", no_args_is_help=True)
    buildings.command("list")(list_buildings)
    buildings.command("create")(create_building)
    app.add_typer(buildings, name="buildings")

    levels = typer.Typer(help="A building's levels (floors).", no_args_is_help=True)
    levels.command("list")(list_levels)
    levels.command("create")(create_level)
    app.add_typer(levels, name="levels")

    lamps = typer.Typer(help="A building's lamps.", no_args_is_help=True)
    lamps.command("list")(list_lamps)
    lamps.command("create")(create_lamp)
    lamps.command("import")(import_lamps)
    lamps.command("template")(lamps_template)
    app.add_typer(lamps, name="lamps")

    georeference = typer.Typer(
        help="Where a building sits on the Earth (WGS84).", no_args_is_help=True
    )
    georeference.command("set")(set_georeference)
    georeference.command("test")(try_georeference)
    app.add_typer(georeference, name="georeference")

    cameras = typer.Typer(help="Camera profiles and their calibration.", no_args_is_help=True)
    cameras.command("list")(list_cameras)
    cameras.command("calibrate")(camera_calibrate)
    cameras.command("row-time")(camera_row_time)
    app.add_typer(cameras, name="cameras")

    keys = typer.Typer(help="API keys (scope admin).", no_args_is_help=True)
    keys.command("create")(create_key)
    keys.command("list")(list_keys)
    keys.command("revoke")(revoke_key)
    app.add_typer(keys, name="keys")

    survey = typer.Typer(help="Survey checks and lamp export.", no_args_is_help=True)
    survey.command("check")(survey_check)
    survey.command("export")(survey_export)
    app.add_typer(survey, name="survey")

    rss = typer.Typer(help="Photodiode RSS models.", no_args_is_help=True)
    rss.command("fit")(rss_fit)
    app.add_typer(rss, name="rss")

    register_extensions(app)
    _plain_help(app)
    return app


# ==============================================================================================
# EXTENSION POINT — commands owned by other engineers.
#
# The simulator adds `simulate` in client/sim/cli.py and the evaluator adds `eval` in
# client/evaluate/cli.py. Each module exposes
#
#     def register(app: typer.Typer) -> None: ...
#
# and may use `open_client(ctx)` (honours --server / --key) and `report_error(error)`.
# Registering imports nothing heavy; each command checks its extra (client._extras) first.
# ==============================================================================================
EXTENSION_MODULES: tuple[str, ...] = ("client.sim.cli", "client.evaluate.cli")


def register_extensions(app: typer.Typer, modules: Sequence[str] = EXTENSION_MODULES) -> None:
    """Import each extension module and call its ``register(app)``."""
    for module_name in modules:
        importlib.import_module(module_name).register(app)


app = build_app()


def main() -> None:
    """Entry point of the ``onelamp`` script.

    A command's own errors are reported where they happen (:func:`open_client`); what still
    escapes as a client or file error is the user's situation, not a bug: one line, status 1.
    """
    try:
        app()
    except OneLampError as error:
        report_error(error)
        sys.exit(1)
    except OSError as error:
        where = f"{error.filename}: " if error.filename else ""
        _error_console().print(f"error: {where}{error.strerror or error}", markup=False)
        sys.exit(1)


if __name__ == "__main__":
    # Run as ``python -m client.cli`` this file is ``__main__``, a second copy of the module:
    # dispatch through the importable one so extension commands share its state.
    from client.cli import main as _main

    _main()
