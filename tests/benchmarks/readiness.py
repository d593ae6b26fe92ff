"""Waiting for a benchmark's own server to answer ``/readyz``, on a machine that may be busy.

The benchmarks start ``python -m server serve`` and wait for it. On a shared, loaded machine
(a load average of 20 on two cores) the server's imports and migrations alone can take well
over a minute, and ``/readyz`` can take seconds to answer: a fixed 90 s wait with a 1 s
probe then ended the run with a bare "server did not become ready". :func:`wait_ready` waits
up to a deadline the caller sets (``--ready-timeout``), probes with a timeout that grows with
the wait, and on failure says what it saw: how long it waited, the load average, the last
probe's outcome and the end of the server's log.
"""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path

import httpx

#: Default seconds to wait for a server's /readyz (the benchmarks' ``--ready-timeout``).
READY_TIMEOUT_S = 300.0


def _load_average() -> str:
    try:
        return " ".join(f"{x:.1f}" for x in os.getloadavg())
    except OSError:
        return "unknown"


def _log_tail(log: Path | None, lines: int = 30) -> str:
    if log is None or not log.exists():
        return "(no server log)"
    text = log.read_text(errors="replace").splitlines()
    return "\n".join(text[-lines:]) or "(server log empty)"


def wait_ready(
    proc: subprocess.Popen,
    base: str,
    *,
    timeout_s: float = READY_TIMEOUT_S,
    log: Path | None = None,
) -> None:
    """Return once ``base``/readyz answers 200; ``SystemExit`` with the evidence if the server
    exits first or ``timeout_s`` passes (the server is then killed)."""
    started = time.monotonic()
    deadline = started + timeout_s
    last = "no answer yet"
    while True:
        waited = time.monotonic() - started
        if proc.poll() is not None:
            raise SystemExit(
                f"the server exited with code {proc.returncode} after {waited:.0f} s "
                f"(load average {_load_average()}):\n{_log_tail(log)}"
            )
        if time.monotonic() > deadline:
            proc.kill()
            proc.wait()
            raise SystemExit(
                f"the server did not answer /readyz with 200 within {timeout_s:.0f} s (last "
                f"probe: {last}; load average {_load_average()}; raise --ready-timeout on a "
                f"busy machine). Its log ends:\n{_log_tail(log)}"
            )
        # A busy machine answers slowly: the probe's own timeout grows with the wait (1-10 s).
        probe_s = min(10.0, 1.0 + waited / 10.0)
        try:
            r = httpx.get(f"{base}/readyz", timeout=probe_s)
            if r.status_code == 200:
                return
            last = f"{r.status_code} {r.text[:120]}"
        except httpx.TransportError as exc:
            last = f"{type(exc).__name__}"
        time.sleep(0.3)
