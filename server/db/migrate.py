"""Run the Alembic migrations programmatically (start-up, tests, ``python -m server migrate``)."""

from __future__ import annotations

import sysconfig
from collections.abc import Callable
from pathlib import Path

from alembic import command
from alembic.config import Config
from sqlalchemy import Connection, Engine, text


def _migrations_dir() -> Path:
    """The checkout's ``migrations/`` (source and editable installs), else the copy a wheel
    installs as data files (pyproject's ``[tool.setuptools.data-files]``)."""
    checkout = Path(__file__).resolve().parents[2] / "migrations"
    if (checkout / "env.py").is_file():
        return checkout
    return Path(sysconfig.get_path("data")) / "share" / "onelamp" / "migrations"


MIGRATIONS_DIR = _migrations_dir()
# Replicas starting together must not migrate at the same time.
_ADVISORY_LOCK_KEY = 0x0E1A_4D0E


def alembic_config(url: str) -> Config:
    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS_DIR))
    cfg.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    return cfg


def upgrade(
    engine: Engine,
    revision: str = "head",
    *,
    then: Callable[[Connection], None] | None = None,
) -> None:
    """Bring the database to ``revision``; run ``then`` on the same locked transaction."""
    cfg = alembic_config(engine.url.render_as_string(hide_password=False))
    with engine.begin() as connection:
        if connection.dialect.name == "postgresql":
            connection.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": _ADVISORY_LOCK_KEY})
        cfg.attributes["connection"] = connection
        command.upgrade(cfg, revision)
        if then is not None:
            then(connection)


def downgrade(engine: Engine, revision: str) -> None:
    cfg = alembic_config(engine.url.render_as_string(hide_password=False))
    with engine.begin() as connection:
        cfg.attributes["connection"] = connection
        command.downgrade(cfg, revision)
