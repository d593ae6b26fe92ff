"""Structured logs: one JSON object per line (or readable text on a terminal), carrying the
request id; secrets redacted.

``ONELAMP_LOG_FORMAT`` is ``auto`` (the default: text when stderr is a terminal, JSON when it
is a pipe or a file, as under a supervisor or in a container), ``text`` or ``json``.
:func:`configure_logging` installs the one handler on the root logger before anything logs, so
Alembic's migration lines and uvicorn's lines come out in the same format as the service's.

Every record logged while a request is handled carries that request's id (a context
variable set by the observability middleware, copied into the threadpool with the request),
the same id the response carries in ``X-Request-ID`` and problem bodies carry as
``request_id``. The access log (logger ``onelamp.access``) writes one record per request with
the route template, status, latency and the key id (never the secret).

Secrets never reach a log line: API key secrets (``olk.<key_id>.<token>``) and every secret
registered with :func:`register_secret` (the bootstrap admin key) are replaced by the
formatter itself, whatever logger, message or exception text carried them.
"""

from __future__ import annotations

import contextvars
import json
import logging
import logging.config
import re
import sys
import threading
from datetime import UTC, datetime
from typing import Any, TextIO

REQUEST_ID: contextvars.ContextVar[str | None] = contextvars.ContextVar(
    "onelamp_request_id", default=None
)

_KEY_SECRET = re.compile(r"\bolk\.(key_[0-9A-Za-z]+)\.[A-Za-z0-9_\-]+")
_secrets: set[str] = set()
_secrets_lock = threading.Lock()

# LogRecord attributes that are not "extra" fields.
_STANDARD = set(logging.LogRecord("x", logging.INFO, "x", 0, "x", None, None).__dict__) | {
    "message",
    "asctime",
    "color_message",
    "taskName",
}


def register_secret(secret: str | None) -> None:
    """Never let ``secret`` appear in a log line (the admin key, at app creation), however
    short it is: a weak key refused at start-up may still reach an embedded app."""
    if secret:
        with _secrets_lock:
            _secrets.add(secret)


def redact(text: str) -> str:
    if "olk." in text:
        text = _KEY_SECRET.sub(r"olk.\1.[redacted]", text)
    for secret in _secrets:
        if secret in text:
            text = text.replace(secret, "[redacted]")
    return text


class JsonFormatter(logging.Formatter):
    """``{"ts", "level", "logger", "msg", "request_id", ...extra fields, "exc"}`` per line."""

    def format(self, record: logging.LogRecord) -> str:
        out: dict[str, Any] = {
            "ts": datetime.fromtimestamp(record.created, UTC).isoformat(timespec="milliseconds"),
            "level": record.levelname.lower(),
            "logger": record.name,
            "msg": record.getMessage(),
        }
        rid = getattr(record, "request_id", None) or REQUEST_ID.get()
        if rid:
            out["request_id"] = rid
        for key, value in record.__dict__.items():
            if key not in _STANDARD and key not in out and not key.startswith("_"):
                out[key] = value
        if record.exc_info:
            out["exc_type"] = record.exc_info[0].__name__ if record.exc_info[0] else None
            out["exc"] = self.formatException(record.exc_info)
        return redact(json.dumps(out, default=str, ensure_ascii=False))


class TextFormatter(logging.Formatter):
    """Plain lines for a terminal, with the request id and the same redaction."""

    def __init__(self) -> None:
        super().__init__("%(asctime)s %(levelname)s %(name)s [%(rid)s] %(message)s")

    def format(self, record: logging.LogRecord) -> str:
        record.rid = getattr(record, "request_id", None) or REQUEST_ID.get() or "-"
        return redact(super().format(record))


def resolve_format(fmt: str, stream: TextIO | None = None) -> str:
    """``auto`` becomes ``text`` on a terminal and ``json`` otherwise; the others stay."""
    if fmt != "auto":
        return fmt
    stream = sys.stderr if stream is None else stream
    try:
        return "text" if stream.isatty() else "json"
    except (AttributeError, ValueError):  # a replaced or closed stream is not a terminal
        return "json"


def configure_logging(fmt: str, level: str) -> str:
    """Route every logger through one redacting handler on stderr; returns the format used.

    Called once at start-up, before the migrations run: Alembic (configured without an ini
    file, so it installs no handler of its own) then logs through the root logger too.
    """
    resolved = resolve_format(fmt)
    logging.config.dictConfig(uvicorn_log_config(resolved, level))
    return resolved


def uvicorn_log_config(fmt: str, level: str) -> dict[str, Any]:
    """A ``logging.config`` dict for uvicorn: every logger through one redacting formatter.

    ``fmt`` may be ``auto`` (resolved against stderr here, in the process that serves).
    uvicorn's own access log is turned off (the service writes its own, with the route
    template and request id), so the dict keeps only its error logger.
    """
    fmt = resolve_format(fmt)
    formatter = (
        {"()": "server.observability.logs.JsonFormatter"}
        if fmt == "json"
        else {"()": "server.observability.logs.TextFormatter"}
    )
    lvl = level.upper()
    quiet = lvl if lvl == "DEBUG" else "WARNING"
    return {
        "version": 1,
        "disable_existing_loggers": False,
        "formatters": {"default": formatter},
        "handlers": {
            "default": {
                "class": "logging.StreamHandler",
                "formatter": "default",
                "stream": "ext://sys.stderr",
            }
        },
        "loggers": {
            "": {"handlers": ["default"], "level": lvl},
            "uvicorn": {"handlers": [], "level": lvl, "propagate": True},
            "uvicorn.error": {"handlers": [], "level": lvl, "propagate": True},
            "uvicorn.access": {"handlers": [], "level": "WARNING", "propagate": False},
            # Alembic >= 1.18 announces each of its built-in autogenerate plugins at info on
            # every start ("setup plugin ..."): start-up noise, kept for debug.
            "alembic.runtime.plugins": {"handlers": [], "level": quiet, "propagate": True},
        },
    }
