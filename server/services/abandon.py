"""Dropping the rest of a request's work once its client has left.

See docs/api.md#overload-and-timeouts.

The upload routes hand their service a ``client_present`` check (``server.api.observe``),
asked between stages; a client that has gone gets :class:`~server.errors.ClientGone` (499)
instead of the remaining decodes and fits, counted in
``onelamp_abandoned_requests_total{path, stage}``.
"""

from __future__ import annotations

from collections.abc import Callable

from server.errors import ClientGone
from server.observability.metrics import ABANDONED

ClientPresent = Callable[[], bool]


def always_present() -> bool:
    """The check of a caller that has no client to lose (scripts, tests)."""
    return True


def abandon_if_gone(client_present: ClientPresent, path: str, stage: str) -> None:
    """Raise :class:`ClientGone` (and count it) when the client of ``path`` has left."""
    if not client_present():
        ABANDONED.labels(path=path, stage=stage).inc()
        raise ClientGone(f"The client left {stage.replace('-', ' ')}; the request was dropped.")
