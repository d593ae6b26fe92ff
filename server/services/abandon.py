"""Dropping the rest of a request's work once its client has left.

See docs/api.md#overload-and-timeouts.

The routes that do heavy work hand their service a ``client_present`` check
(``server.api.observe``), asked between stages; a client that has gone gets
:class:`~server.errors.ClientGone` (499) instead of the remaining decodes and fits, counted in
``onelamp_abandoned_requests_total{path, stage}``. Inside the vision stage the check is asked
per candidate lamp, through :func:`during`, at most every :data:`CHECK_EVERY_S`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from server.errors import ClientGone
from server.observability.metrics import ABANDONED

ClientPresent = Callable[[], bool]

#: Shortest wall time between two asks inside a stage: each ask is a hop to the event loop
#: (tens of µs), a candidate lamp's measurement costs milliseconds, so a client that left is
#: noticed within one candidate and a frame of many small candidates pays few hops.
CHECK_EVERY_S = 0.01


def always_present() -> bool:
    """The check of a caller that has no client to lose (scripts, tests)."""
    return True


def abandon_if_gone(client_present: ClientPresent, path: str, stage: str) -> None:
    """Raise :class:`ClientGone` (and count it) when the client of ``path`` has left."""
    if not client_present():
        ABANDONED.labels(path=path, stage=stage).inc()
        raise ClientGone(f"The client left {stage.replace('-', ' ')}; the request was dropped.")


def during(client_present: ClientPresent, path: str, stage: str) -> Callable[[], None]:
    """A checkpoint for inside a stage (the vision's loop over candidate lamps): each call
    raises :class:`ClientGone` when the client has left, asking ``client_present`` at most
    every :data:`CHECK_EVERY_S` (the first call always asks)."""
    if client_present is always_present:
        return _nothing
    last = -math.inf

    def checkpoint() -> None:
        nonlocal last
        now = time.monotonic()
        if now - last < CHECK_EVERY_S:
            return
        last = now
        abandon_if_gone(client_present, path, stage)

    return checkpoint


def _nothing() -> None:
    return None
