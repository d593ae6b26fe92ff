"""``python -m server``: migrate, seed the demo building, serve.

python -m server serve [--host 127.0.0.1] [--port 8000] [--workers N] [--no-demo]
python -m server migrate
python -m server admin-key [--data-dir DIR]
python -m server openapi [PATH]
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path

from server.admin_key import ENV_VAR as ADMIN_ENV_VAR
from server.admin_key import WeakAdminKey, resolve_admin_key
from server.device_key import WeakDeviceIdKey, resolve_device_key
from server.native import export_blas_threads
from server.settings import Settings

log = logging.getLogger("onelamp")


def _prepare(settings: Settings, seed: bool) -> None:
    from sqlalchemy import Connection
    from sqlalchemy.orm import Session

    from server.db.migrate import upgrade
    from server.db.session import make_engine

    if settings.is_sqlite:
        settings.data_dir.mkdir(parents=True, exist_ok=True)

    def seed_demo_building(connection: Connection) -> None:
        from server.services.demo import seed_demo

        with Session(bind=connection, join_transaction_mode="create_savepoint") as session:
            if seed_demo(session):
                session.commit()
                print("Seeded the demo building 'demo' (camera 'demo-phone').", flush=True)

    engine = make_engine(settings.resolved_database_url)
    try:
        upgrade(engine, then=seed_demo_building if seed else None)
    finally:
        engine.dispose()


def cmd_serve(args: argparse.Namespace) -> int:
    import uvicorn

    if args.data_dir:
        os.environ["ONELAMP_DATA_DIR"] = args.data_dir
    try:
        first = Settings()
        _announce_admin_key(first.data_dir, show=first.print_admin_key)
        given = first.device_id_key.get_secret_value() if first.device_id_key else None
        resolve_device_key(given, first.data_dir)  # made once here, before any worker
    except (WeakAdminKey, WeakDeviceIdKey) as exc:
        # Refused before anything listens: a clear line, not a traceback.
        print(f"onelamp serve: {exc}", file=sys.stderr, flush=True)
        return 2
    settings = Settings()
    # Before _prepare imports numpy; uvicorn's worker processes inherit the environment.
    export_blas_threads(settings.blas_threads)
    _prepare(settings, seed=settings.seed_demo and not args.no_demo)
    _metrics_dir(args.workers)
    print(f"OneLamp on http://{args.host}:{args.port}  (docs at /docs)", flush=True)
    from server.observability.logs import uvicorn_log_config

    uvicorn.run(
        "server.main:app",
        host=args.host,
        port=args.port,
        workers=args.workers,
        log_level=settings.log_level,
        # Text on a terminal, else one JSON line per record (ONELAMP_LOG_FORMAT); the service
        # writes its own access log, with route templates and request ids, instead of uvicorn's.
        log_config=uvicorn_log_config(settings.log_format, settings.log_level),
        access_log=False,
        # uvicorn's own protocol, with a bound on the time to send the request headers.
        http="server.api.slow_clients:HeaderTimeoutProtocol",
        # Behind a proxy the client is taken from X-Forwarded-For only when the peer is one of
        # forwarded_allow_ips (uvicorn's default: $FORWARDED_ALLOW_IPS, else 127.0.0.1); the
        # per-address limit on failed authentication counts that client.
        proxy_headers=args.proxy_headers,
        forwarded_allow_ips=args.forwarded_allow_ips,
    )
    return 0


def _announce_admin_key(data_dir: Path, *, show: bool = True) -> None:
    """Put the admin key in force into the environment (uvicorn's workers re-read it) and
    say where it comes from; a generated key is printed once, when it is created, unless
    ``show`` is off (``ONELAMP_PRINT_ADMIN_KEY=false``, as in the image: docs/architecture.md)."""
    key = resolve_admin_key(data_dir)
    os.environ[ADMIN_ENV_VAR] = key.secret
    if key.source == "environment":
        print("Admin key: taken from ONELAMP_ADMIN_KEY.", flush=True)
    elif key.source == "created" and not show:
        print(
            f"Admin key: generated and stored in {key.path}, readable by its owner only "
            "('onelamp admin-key' prints it; not printed here: ONELAMP_PRINT_ADMIN_KEY=false).",
            flush=True,
        )
    elif key.source == "created":
        print(f"Admin key: {key.secret}", flush=True)
        print(
            f"  (generated once and stored in {key.path}, readable by you only; "
            "'onelamp admin-key' prints it again; ONELAMP_ADMIN_KEY overrides it)",
            flush=True,
        )
    else:
        print(f"Admin key: stored in {key.path} ('onelamp admin-key' prints it).", flush=True)


def cmd_admin_key(args: argparse.Namespace) -> int:
    if args.data_dir:
        os.environ["ONELAMP_DATA_DIR"] = args.data_dir
    try:
        print(resolve_admin_key(Settings().data_dir).secret)
    except WeakAdminKey as exc:
        print(f"onelamp admin-key: {exc}", file=sys.stderr, flush=True)
        return 2
    return 0


def _metrics_dir(workers: int) -> None:
    """Several workers share their Prometheus samples through PROMETHEUS_MULTIPROC_DIR.

    Set before any worker imports prometheus_client. A directory given by the operator is
    emptied of the previous run's files; without one, a fresh temporary one is made."""
    import tempfile

    given = os.environ.get("PROMETHEUS_MULTIPROC_DIR")
    if given:
        path = Path(given)
        path.mkdir(parents=True, exist_ok=True)
        for stale in path.glob("*.db"):
            stale.unlink()
    elif workers > 1:
        os.environ["PROMETHEUS_MULTIPROC_DIR"] = tempfile.mkdtemp(prefix="onelamp-metrics-")


def cmd_migrate(_: argparse.Namespace) -> int:
    _prepare(Settings(), seed=False)
    print("Database is at the newest schema.")
    return 0


def cmd_openapi(args: argparse.Namespace) -> int:
    from server.openapi import write_openapi

    path = Path(args.path)
    write_openapi(path)
    print(f"Wrote {path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m server",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True)
    serve = sub.add_parser("serve", help="migrate, seed the demo building and serve HTTP")
    serve.add_argument("--host", default="127.0.0.1")
    serve.add_argument("--port", type=int, default=8000)
    serve.add_argument("--workers", type=int, default=1)
    serve.add_argument("--data-dir", default=None)
    serve.add_argument("--no-demo", action="store_true", help="do not seed the demo building")
    serve.add_argument("--proxy-headers", action="store_true")
    serve.add_argument(
        "--forwarded-allow-ips",
        default=None,
        help="proxies (addresses or networks, comma-separated) trusted with --proxy-headers",
    )
    serve.set_defaults(func=cmd_serve)
    sub.add_parser("migrate", help="bring the database to the newest schema").set_defaults(
        func=cmd_migrate
    )
    ak = sub.add_parser(
        "admin-key",
        help="print the admin key (ONELAMP_ADMIN_KEY, else the one stored in the data directory)",
    )
    ak.add_argument("--data-dir", default=None)
    ak.set_defaults(func=cmd_admin_key)
    op = sub.add_parser("openapi", help="write the OpenAPI document as YAML")
    op.add_argument("path", nargs="?", default="openapi.yaml")
    op.set_defaults(func=cmd_openapi)
    args = parser.parse_args(argv)
    from server.observability.logs import configure_logging

    # Before the migrations: Alembic's lines take the same formatter as the service's.
    settings = Settings()
    configure_logging(settings.log_format, settings.log_level)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
