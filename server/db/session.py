"""Engine and session factory. The app's lifespan owns the engine; requests own sessions."""

from __future__ import annotations

from typing import Any

from sqlalchemy import Engine, create_engine, event, text
from sqlalchemy.orm import Session, sessionmaker

from server.db.repositories import count_locate_input_changes_in_flush

# On every session, not only the app's factory: the seeding, the CLI and tests write through
# sessions of their own, and a change they miss would let a worker reuse a stale read.
event.listen(Session, "before_flush", count_locate_input_changes_in_flush)


def make_engine(url: str, **kwargs: Any) -> Engine:
    """Create the engine for ``url``, with SQLite made safe for a threaded server."""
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
    if url.startswith("postgresql"):
        # A database host that does not answer must fail fast (503), not hang the worker.
        kwargs.setdefault("connect_args", {}).setdefault("connect_timeout", 3)
    kwargs.setdefault("pool_pre_ping", True)
    kwargs.setdefault("pool_size", 10)
    kwargs.setdefault("max_overflow", 10)
    kwargs.setdefault("pool_timeout", 5)
    return create_engine(url, **kwargs)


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
