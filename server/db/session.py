"""Engine and session factory. The app's lifespan owns the engine; requests own sessions."""

from __future__ import annotations

import time
from typing import Any

from sqlalchemy import URL, Engine, create_engine, event, make_url, text
from sqlalchemy.orm import Session, sessionmaker

from server.db.repositories import count_locate_input_changes_in_flush
from server.settings import Settings

# On every session, not only the app's factory: the seeding, the CLI and tests write through
# sessions of their own, and a change they miss would let a worker reuse a stale read.
event.listen(Session, "before_flush", count_locate_input_changes_in_flush)


def make_engine(url: str, settings: Settings | None = None, **kwargs: Any) -> Engine:
    """Create the engine for ``url``, with SQLite made safe for a threaded server.

    With ``settings`` (the service's engine) a PostgreSQL engine bounds every wait on the
    database (see :func:`_bound_waits`); tools and migrations pass none and only bound the
    connect."""
    if url.startswith("sqlite"):
        connect_args = kwargs.pop("connect_args", {})
        connect_args.setdefault("check_same_thread", False)
        connect_args.setdefault("timeout", 30)
        engine = create_engine(url, connect_args=connect_args, **kwargs)

        @event.listens_for(engine, "connect")
        def _sqlite_pragmas(dbapi_conn: Any, _record: Any) -> None:
            cur = dbapi_conn.cursor()
            cur.execute("PRAGMA foreign_keys=ON")
            cur.execute("PRAGMA journal_mode=WAL")
            cur.execute("PRAGMA busy_timeout=30000")
            cur.close()

        return engine
    postgres = url.startswith("postgresql")
    if postgres:
        # A database host that does not answer must fail fast (503), not hang the worker.
        connect_timeout = settings.db_connect_timeout_s if settings else 3
        kwargs.setdefault("connect_args", {}).setdefault("connect_timeout", connect_timeout)
        if settings is not None:
            kwargs["connect_args"].update(_socket_options(settings, make_url(url)))
    kwargs.setdefault("pool_pre_ping", True)
    kwargs.setdefault("pool_size", 10)
    kwargs.setdefault("max_overflow", 10)
    kwargs.setdefault("pool_timeout", settings.db_pool_timeout_s if settings else 5)
    engine = create_engine(url, **kwargs)
    if postgres and settings is not None and url.startswith("postgresql+psycopg"):
        _bound_waits(engine, settings)
    return engine


def _socket_options(settings: Settings, url: URL) -> dict[str, Any]:
    # Server side: a statement that runs too long is cancelled by the database itself. Added
    # to the URL's own options (a search_path, say), which connect_args would replace.
    given = url.query.get("options", "")
    options = " ".join(given) if isinstance(given, tuple) else given
    timeout = f"-c statement_timeout={int(settings.db_statement_timeout_s * 1000)}"
    return {
        "options": f"{options} {timeout}".strip(),
        # TCP: a peer that vanished (a partition drops packets) is noticed on idle pooled
        # connections, and unacknowledged data fails the socket.
        "keepalives": 1,
        "keepalives_idle": 5,
        "keepalives_interval": 2,
        "keepalives_count": 2,
        "tcp_user_timeout": int(settings.db_io_timeout_s * 1000),
    }


class DatabaseHung:
    """After the database failed to answer in time, it is taken as down for ``hold_s``: new
    round trips and connects fail at once instead of each waiting out its own timeout, so a
    request meets at most one timeout. (A database that stops, e.g. SIGSTOP or a failover,
    still accepts TCP and acknowledges packets: only a client-side timeout notices it.)"""

    def __init__(self, hold_s: float) -> None:
        self.hold_s = hold_s
        self._until = 0.0

    def trip(self) -> None:
        self._until = time.monotonic() + self.hold_s

    @property
    def holding(self) -> bool:
        return time.monotonic() < self._until


def _bound_waits(engine: Engine, settings: Settings) -> None:
    """Every round trip of the engine's psycopg connections (queries, commits, the pool's
    pings) gives up after ``db_io_timeout_s``: the connection is closed (so the pool drops
    it) and ``OperationalError`` raised, which the service treats as the database being down
    (cached locates, 503 elsewhere)."""
    import psycopg

    io_timeout_s = settings.db_io_timeout_s
    hung = DatabaseHung(settings.db_down_hold_s)

    class BoundedConnection(psycopg.Connection):
        def wait(self, gen: Any, interval: float = 0.1, timeout: float | None = None) -> Any:
            if timeout is not None and timeout <= io_timeout_s:
                return super().wait(gen, interval, timeout)  # psycopg's own bounded waits
            if hung.holding:
                gen.close()
                self.close()
                raise psycopg.OperationalError("the database did not answer lately")
            try:
                return super().wait(gen, interval, io_timeout_s)
            except psycopg.errors._WaitTimeout:
                hung.trip()
                self.close()
                raise psycopg.OperationalError(
                    f"the database did not answer within {io_timeout_s:g} s"
                ) from None

    @event.listens_for(engine, "do_connect")
    def _connect(_dialect: Any, _record: Any, cargs: Any, cparams: Any) -> Any:
        if hung.holding:
            raise psycopg.OperationalError("the database did not answer lately")
        try:
            return BoundedConnection.connect(*cargs, **cparams)
        except psycopg.OperationalError:
            hung.trip()
            raise


def make_session_factory(engine: Engine) -> sessionmaker[Session]:
    return sessionmaker(bind=engine, expire_on_commit=False, autoflush=False)


def ping(engine: Engine) -> bool:
    """Whether the database answers a trivial query (readiness)."""
    try:
        with engine.connect() as conn:
            conn.execute(text("SELECT 1"))
    except Exception:
        return False
    return True
