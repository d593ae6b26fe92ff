"""The outage backlog on disk: a worker that dies holding fixes leaves them to the next.

A worker's :class:`~server.services.fixlog.FixBacklog` lives in memory, so a crash (SIGKILL,
the OOM killer, a segfault in a codec) lost every fix it held, uncounted. Each worker
therefore mirrors its backlog in its own file under ``<data_dir>/fix-backlog/``, appending a
line when a fix is held (``{"seq", "fix"}``) and when it is written or dropped
(``{"done": seq}``); the file is emptied whenever the backlog is. The worker holds an
exclusive ``flock`` on its file while it lives, which the kernel releases however it ends: on
start-up a worker takes over every file of the same database whose lock it can take (its
writer is gone), re-holds the fixes not marked done, counts them in
``onelamp_fix_log_recovered_total`` and deletes the file. A clean shutdown leaves a
non-empty file for the next start the same way.

Lines are flushed to the kernel as they are written, which survives the process, not the
machine (no ``fsync`` per fix). A line cut short by a crash, or one that cannot be read, is
counted lost (``reason="spool-unreadable"``). The file holds what the fix log row will hold
(the keyed device pseudonym, never the id; no frame), mode 0600. Files are named by a
fingerprint of the database URL, so a data directory shared by two databases (a developer's,
the tests') never replays one's fixes into the other.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: no spool, the backlog stays in memory
    fcntl = None  # type: ignore[assignment]

log = logging.getLogger("onelamp.fixlog")

DIRECTORY = "fix-backlog"


def _fingerprint(database_url: str) -> str:
    return hashlib.sha256(database_url.encode("utf-8")).hexdigest()[:16]


class FixSpool:
    """One worker's spool file (see the module notes); entries are JSON-able dicts. The file
    is made on the first fix held, so a worker that never meets an outage writes nothing."""

    def __init__(self, data_dir: Path, database_url: str) -> None:
        self.directory = data_dir / DIRECTORY
        self.prefix = _fingerprint(database_url)
        self.path = self.directory / f"{self.prefix}-{uuid.uuid4().hex}.jsonl"
        self._file: IO[str] | None = None

    def _open(self) -> IO[str]:
        if self._file is None:
            if fcntl is None:  # pragma: no cover
                raise OSError("no flock on this platform")
            self.directory.mkdir(parents=True, exist_ok=True, mode=0o700)
            fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY | os.O_APPEND, 0o600)
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            self._file = os.fdopen(fd, "a", encoding="utf-8")
        return self._file

    def _line(self, entry: dict[str, Any]) -> None:
        f = self._open()
        f.write(json.dumps(entry, separators=(",", ":")) + "\n")
        f.flush()

    def add(self, seq: int, fix: dict[str, Any]) -> None:
        """Raises ``OSError`` when the data directory cannot hold the spool."""
        self._line({"seq": seq, "fix": fix})

    def done(self, seq: int) -> None:
        self._line({"done": seq})

    def clear(self) -> None:
        """Nothing is held any more: the file starts again empty."""
        if self._file is not None:
            self._file.flush()
            os.ftruncate(self._file.fileno(), 0)

    def close(self, *, keep: bool) -> None:
        """At shutdown: leave the file to the next worker (``keep``) or remove it; unlock."""
        if self._file is None:
            return
        if not keep:
            self.path.unlink(missing_ok=True)
        self._file.close()  # closing the descriptor releases the lock
        self._file = None

    def orphans(self) -> Iterator[tuple[list[dict[str, Any]], int]]:
        """Take over the files of this database's workers that are gone: for each, the fixes
        it still held (oldest first) and how many of its lines could not be read; each file is
        deleted once read."""
        if fcntl is None or not self.directory.is_dir():
            return
        for path in sorted(self.directory.glob(f"{self.prefix}-*.jsonl")):
            if path == self.path:
                continue
            taken = _take(path)
            if taken is not None:
                yield taken


def _take(path: Path) -> tuple[list[dict[str, Any]], int] | None:
    """The pending fixes of a spool whose writer is gone, or None while it lives (or when the
    file went meanwhile: another worker took it)."""
    assert fcntl is not None
    try:
        fd = os.open(path, os.O_RDWR)
    except FileNotFoundError:
        return None
    with os.fdopen(fd, "r", encoding="utf-8", errors="replace") as f:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return None  # its worker is alive
        if not path.exists():
            return None  # taken and deleted by another worker just before the lock
        held: dict[int, dict[str, Any]] = {}
        unreadable = 0
        for line in f:
            try:
                entry = json.loads(line)
                if "done" in entry:
                    held.pop(int(entry["done"]), None)
                else:
                    held[int(entry["seq"])] = dict(entry["fix"])
            except (ValueError, KeyError, TypeError):
                unreadable += 1
        path.unlink(missing_ok=True)
    return [held[k] for k in sorted(held)], unreadable
