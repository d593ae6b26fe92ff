"""Per-frame work items and results, and the append-only ``results.jsonl`` log.

A :class:`FrameTask` is what one request needs (small and picklable, so it can travel to an
executor's worker); a :class:`FrameResult` is what came back, with the per-frame errors
already computed. Results are appended to ``results.jsonl`` one JSON line each as they arrive;
a restarted run skips every (frame, mode, algorithm, path) already logged with a final
outcome. Transient failures (no answer, 429, 5xx after the client's retries) are logged too,
but retried on the next run; the last line of a key wins.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from client.errors import (
    ApiError,
    OneLampError,
    ServerError,
    TransportError,
    UnexpectedResponseError,
)

__all__ = [
    "AUTO",
    "EstimateResult",
    "FrameResult",
    "FrameTask",
    "ResultsLog",
    "RunKey",
    "latest",
    "load_results",
    "result_from_error",
    "result_from_response",
    "result_without_request",
]

#: Name under which the answer's top-level (chosen) position is reported.
AUTO = "auto"


@dataclass(frozen=True)
class RunKey:
    """What makes two results comparable: the same frame sent the same way."""

    frame_id: str
    mode: str
    algorithm: str
    path: str


@dataclass(frozen=True)
class FrameTask:
    """One request to send.

    Attributes
    ----------
    frame_id : str
    mode : {"paper", "best"}
    algorithm : str
        The request's ``algorithm`` (``"all"``, ``"auto"`` or a name).
    path : {"features", "frame"}
        ``POST /v1/locate`` with ``body``, or ``POST /v1/locate/frame`` with ``image`` and
        ``body`` as the meta.
    body : Mapping
        The JSON body (or meta), ``algorithm`` and ``mode`` already set.
    truth : tuple of float
        True camera position ``(x, y, z)``, metres (``z`` NaN when unknown).
    condition : Mapping
        The frame's condition (the report's grouping keys).
    image : str or None
        Absolute path of the frame's image (frame path only); read by whoever sends it.
    """

    frame_id: str
    mode: str
    algorithm: str
    path: str
    body: Mapping[str, Any]
    truth: tuple[float, float, float]
    condition: Mapping[str, Any] = field(default_factory=dict)
    image: str | None = None

    @property
    def key(self) -> RunKey:
        """The task's identity in ``results.jsonl``."""
        return RunKey(self.frame_id, self.mode, self.algorithm, self.path)


@dataclass(frozen=True)
class EstimateResult:
    """One algorithm's position for one frame, and its error against the truth.

    Attributes
    ----------
    algorithm : str
        ``"auto"`` for the answer's top-level position (the one the server chose).
    position : tuple of float
        Estimated camera position, metres.
    radius_m : float
        Stated 95 % horizontal radius (NaN when none was stated).
    error_h_m : float
        Horizontal error ``hypot(dx, dy)``, metres.
    error_3d_m : float
        3-D error, metres (NaN when the true ``z`` is unknown).
    chosen : str or None
        For ``"auto"``: the algorithm the server picked.
    """

    algorithm: str
    position: tuple[float, float, float]
    radius_m: float
    error_h_m: float
    error_3d_m: float
    chosen: str | None = None

    def to_json(self) -> dict[str, Any]:
        """JSON object (NaN as null)."""
        out: dict[str, Any] = {
            "algorithm": self.algorithm,
            "position": list(self.position),
            "radius_m": _num(self.radius_m),
            "error_h_m": _num(self.error_h_m),
            "error_3d_m": _num(self.error_3d_m),
        }
        if self.chosen is not None:
            out["chosen"] = self.chosen
        return out

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> EstimateResult:
        """Inverse of :meth:`to_json`."""
        x, y, z = (float(v) for v in d["position"])
        return cls(
            algorithm=str(d["algorithm"]),
            position=(x, y, z),
            radius_m=_float(d.get("radius_m")),
            error_h_m=_float(d.get("error_h_m")),
            error_3d_m=_float(d.get("error_3d_m")),
            chosen=d.get("chosen"),
        )


@dataclass(frozen=True)
class FrameResult:
    """The outcome of one :class:`FrameTask`.

    Attributes
    ----------
    frame_id, mode, algorithm, path : str
        As in the task.
    condition : Mapping
    truth : tuple of float
    ok : bool
        The server answered with a position.
    status : int or None
        HTTP status (None when no answer came).
    problem : str or None
        Problem type slug of a failed request (``"insufficient-inputs"``, ``"no-fix"``, …);
        ``"transport-error"`` without an answer, ``"unexpected-response"`` for an unreadable one,
        ``"no-observations"`` for a frame with no lamp in view (not sent: a phone would not ask).
    detail : str or None
        The problem's detail.
    transient : bool
        The failure may go away on retry (no answer, 429, 5xx): a resumed run tries again.
    estimates : tuple of EstimateResult
        ``"auto"`` (the answer's position) first, then each algorithm of ``estimates[]``.
    failed : tuple of (algorithm, reason)
        Algorithms that ran and failed (the answer's ``failed`` list).
    server_ms : float
        The server's ``timing_ms.total`` (NaN when absent).
    elapsed_ms : float
        Wall time of the call on the client, retries included.
    """

    frame_id: str
    mode: str
    algorithm: str
    path: str
    condition: Mapping[str, Any]
    truth: tuple[float, float, float]
    ok: bool
    status: int | None = None
    problem: str | None = None
    detail: str | None = None
    transient: bool = False
    estimates: tuple[EstimateResult, ...] = ()
    failed: tuple[tuple[str, str], ...] = ()
    server_ms: float = math.nan
    elapsed_ms: float = math.nan

    @property
    def key(self) -> RunKey:
        """The result's identity in ``results.jsonl``."""
        return RunKey(self.frame_id, self.mode, self.algorithm, self.path)

    def estimate(self, algorithm: str) -> EstimateResult | None:
        """This frame's estimate by ``algorithm``, if it made one."""
        return next((e for e in self.estimates if e.algorithm == algorithm), None)

    def to_json(self) -> dict[str, Any]:
        """JSON object for one line of ``results.jsonl``."""
        return {
            "frame_id": self.frame_id,
            "mode": self.mode,
            "algorithm": self.algorithm,
            "path": self.path,
            "condition": dict(self.condition),
            "truth": [_num(v) for v in self.truth],
            "ok": self.ok,
            "status": self.status,
            "problem": self.problem,
            "detail": self.detail,
            "transient": self.transient,
            "estimates": [e.to_json() for e in self.estimates],
            "failed": [{"algorithm": a, "reason": r} for a, r in self.failed],
            "server_ms": _num(self.server_ms),
            "elapsed_ms": _num(self.elapsed_ms),
        }

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> FrameResult:
        """Inverse of :meth:`to_json`."""
        tx, ty, tz = (_float(v) for v in d["truth"])
        return cls(
            frame_id=str(d["frame_id"]),
            mode=str(d["mode"]),
            algorithm=str(d["algorithm"]),
            path=str(d["path"]),
            condition=d.get("condition") or {},
            truth=(tx, ty, tz),
            ok=bool(d["ok"]),
            status=d.get("status"),
            problem=d.get("problem"),
            detail=d.get("detail"),
            transient=bool(d.get("transient", False)),
            estimates=tuple(EstimateResult.from_json(e) for e in d.get("estimates") or ()),
            failed=tuple((str(f["algorithm"]), str(f["reason"])) for f in d.get("failed") or ()),
            server_ms=_float(d.get("server_ms")),
            elapsed_ms=_float(d.get("elapsed_ms")),
        )


def _num(value: float | None) -> float | None:
    return None if value is None or not math.isfinite(value) else float(value)


def _float(value: Any) -> float:
    return math.nan if value is None else float(value)


# --- building results -------------------------------------------------------------------------


def _xyz(position: Mapping[str, Any]) -> tuple[float, float, float]:
    return float(position["x"]), float(position["y"]), float(position["z"])


def _estimate(
    algorithm: str,
    position: Mapping[str, Any],
    accuracy: Mapping[str, Any] | None,
    truth: tuple[float, float, float],
    chosen: str | None = None,
) -> EstimateResult:
    p = _xyz(position)
    dx, dy, dz = p[0] - truth[0], p[1] - truth[1], p[2] - truth[2]
    radius = (accuracy or {}).get("horizontal_m")
    return EstimateResult(
        algorithm=algorithm,
        position=p,
        radius_m=_float(radius),
        error_h_m=math.hypot(dx, dy),
        error_3d_m=math.sqrt(dx * dx + dy * dy + dz * dz),  # NaN propagates from an unknown z
        chosen=chosen,
    )


def result_from_response(
    task: FrameTask, response: Mapping[str, Any], elapsed_ms: float = math.nan
) -> FrameResult:
    """The result of a successful locate answer (a JSON object as the server sent it).

    The top-level position becomes estimate ``"auto"`` when ``algorithm`` was ``"all"`` or
    ``"auto"``, else it is reported under the requested algorithm's name; ``estimates[]`` add one
    estimate per algorithm (for ``"all"``).
    """
    truth = task.truth
    top_name = AUTO if task.algorithm in (AUTO, "all") else task.algorithm
    estimates = [
        _estimate(
            top_name,
            response["position"],
            response.get("accuracy"),
            truth,
            chosen=response.get("algorithm") if top_name == AUTO else None,
        )
    ]
    for item in response.get("estimates") or ():
        if item.get("position") is None or item.get("algorithm") in (None, top_name):
            continue
        # Several lamps in view give one estimate per algorithm and lamp: keep the one with
        # the smallest stated radius, the one the server itself would pick.
        candidate = _estimate(str(item["algorithm"]), item["position"], item.get("accuracy"), truth)
        for i, seen in enumerate(estimates):
            if seen.algorithm == candidate.algorithm:
                if _radius_key(candidate) < _radius_key(seen):
                    estimates[i] = candidate
                break
        else:
            estimates.append(candidate)
    failed = tuple(
        (str(f.get("algorithm")), str(f.get("reason") or "failed"))
        for f in response.get("failed") or ()
        if isinstance(f, Mapping)
    )
    timing = response.get("timing_ms") or {}
    return _result(
        task,
        truth=truth,
        ok=True,
        status=200,
        estimates=tuple(estimates),
        failed=failed,
        server_ms=_float(timing.get("total")),
        elapsed_ms=elapsed_ms,
    )


def _result(task: FrameTask, **outcome: Any) -> FrameResult:
    """A result that carries its task's identity (and its truth, unless ``outcome`` says)."""
    outcome.setdefault("truth", task.truth)
    return FrameResult(
        frame_id=task.frame_id,
        mode=task.mode,
        algorithm=task.algorithm,
        path=task.path,
        condition=task.condition,
        **outcome,
    )


def _radius_key(estimate: EstimateResult) -> float:
    return estimate.radius_m if math.isfinite(estimate.radius_m) else math.inf


def result_from_error(
    task: FrameTask, error: OneLampError, elapsed_ms: float = math.nan
) -> FrameResult:
    """The result of a request that failed (after the client's own retries)."""
    status: int | None = None
    detail: str | None = str(error)
    if isinstance(error, ApiError):
        status = error.status
        problem = error.problem.slug or f"http-{error.status}"
        detail = error.detail
        transient = error.status == 429 or isinstance(error, ServerError)
    elif isinstance(error, TransportError):
        problem, transient = "transport-error", True
    elif isinstance(error, UnexpectedResponseError):
        problem, transient = "unexpected-response", False
        status = error.response.status_code
    else:
        problem, transient = type(error).__name__, False
    return _result(
        task,
        ok=False,
        status=status,
        problem=problem,
        detail=detail,
        transient=transient,
        elapsed_ms=elapsed_ms,
    )


def result_without_request(task: FrameTask, problem: str, detail: str) -> FrameResult:
    """The result of a task not worth sending (e.g. no lamp in view: no observations)."""
    return _result(
        task,
        ok=False,
        problem=problem,
        detail=detail,
        elapsed_ms=0.0,
    )


# --- the log ----------------------------------------------------------------------------------


def load_results(path: str | os.PathLike[str]) -> list[FrameResult]:
    """Every readable line of a ``results.jsonl``, in file order.

    A line cut short by a hard kill (the last one) is skipped rather than failing the run.
    """
    file = Path(path)
    if not file.exists():
        return []
    results: list[FrameResult] = []
    with file.open(encoding="utf-8") as fh:
        for line in fh:
            line = line.strip()
            if not line:
                continue
            try:
                results.append(FrameResult.from_json(json.loads(line)))
            except (ValueError, KeyError, TypeError):
                continue
    return results


def latest(results: Iterable[FrameResult]) -> dict[RunKey, FrameResult]:
    """The last result of every key (a retried transient failure is superseded)."""
    out: dict[RunKey, FrameResult] = {}
    for result in results:
        out[result.key] = result
    return out


class ResultsLog:
    """Append-only ``results.jsonl``: one line per result, flushed as it is written.

    Parameters
    ----------
    path : path
        The file; created with its directory when missing.
    fsync : bool
        Also ``os.fsync`` after each line (survives a power cut, costs a disk flush per frame).
    """

    def __init__(self, path: str | os.PathLike[str], *, fsync: bool = False) -> None:
        self.path = Path(path)
        self.fsync = fsync
        self._fh: IO[str] | None = None

    def done(self) -> set[RunKey]:
        """Keys whose latest result is final (not transient): a resumed run skips them."""
        return {key for key, r in latest(load_results(self.path)).items() if not r.transient}

    def results(self) -> list[FrameResult]:
        """The latest result of every key logged so far."""
        return list(latest(load_results(self.path)).values())

    def open(self) -> ResultsLog:
        """Open for appending (also done by the first :meth:`append`)."""
        if self._fh is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._repair_tail()
            self._fh = self.path.open("a", encoding="utf-8")
        return self

    def _repair_tail(self) -> None:
        # A hard kill can leave a line without its newline; start the next one on a new line.
        if self.path.exists() and self.path.stat().st_size:
            with self.path.open("rb") as fh:
                fh.seek(-1, os.SEEK_END)
                last = fh.read(1)
            if last != b"\n":
                with self.path.open("a", encoding="utf-8") as fh:
                    fh.write("\n")

    def append(self, result: FrameResult) -> None:
        """Write one result and flush it to the OS."""
        fh = self.open()._fh
        assert fh is not None
        fh.write(json.dumps(result.to_json(), separators=(",", ":"), allow_nan=False) + "\n")
        fh.flush()
        if self.fsync:
            os.fsync(fh.fileno())

    def extend(self, results: Sequence[FrameResult]) -> None:
        """Write several results."""
        for result in results:
            self.append(result)

    def close(self) -> None:
        """Close the file."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def reset(self) -> None:
        """Discard every logged result (a fresh run)."""
        self.close()
        self.path.unlink(missing_ok=True)

    def __enter__(self) -> ResultsLog:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()
