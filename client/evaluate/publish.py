"""Publish an evaluation's ``report.json`` and results to the service, so the building's
console shows them (``POST /v1/buildings/{id}/reports``, docs/api.md#evaluation-reports).

Of each result only what the console draws is sent (the truth and every estimate's errors):
the service keeps no more, and a long run's log stays within its body limit for longer.
"""

from __future__ import annotations

import json
import uuid
from pathlib import Path
from typing import Any

from client._client import OneLampClient
from client.evaluate.records import latest, load_results

__all__ = ["publish_body", "publish_report"]

_ESTIMATE_FIELDS = ("algorithm", "position", "radius_m", "error_h_m", "error_3d_m")
_RESULT_FIELDS = ("frame_id", "mode", "algorithm", "path", "truth")


def _slim(line: dict[str, Any]) -> dict[str, Any]:
    out = {k: line[k] for k in _RESULT_FIELDS if k in line}
    out["estimates"] = [
        {k: e[k] for k in _ESTIMATE_FIELDS if k in e} for e in line.get("estimates") or ()
    ]
    return out


def publish_body(out_dir: str | Path, name: str | None = None) -> dict[str, Any]:
    """The request body for the run in ``out_dir`` (its ``report.json`` and the latest result
    of every frame, mode and algorithm in ``results.jsonl``).

    Raises
    ------
    FileNotFoundError
        ``out_dir`` has no ``report.json``.
    """
    root = Path(out_dir)
    report = json.loads((root / "report.json").read_text(encoding="utf-8"))
    results = latest(load_results(root / "results.jsonl")).values()
    body: dict[str, Any] = {
        "report": report,
        "results": [_slim(r.to_json()) for r in results],
    }
    if name:
        body["name"] = name
    return body


def publish_report(
    client: OneLampClient, building_id: str, out_dir: str | Path, name: str | None = None
) -> dict[str, Any]:
    """POST the run in ``out_dir`` as a report of ``building_id``; returns its summary
    (``report_id``, ``bytes``, ...). Raises the client's errors (403 without a survey key,
    404 for an unknown building, 413 past the server's ``max_report_bytes``)."""
    answer = client.request_json(
        "POST",
        f"/v1/buildings/{building_id}/reports",
        json=publish_body(out_dir, name),
        idempotency_key=uuid.uuid4().hex,
    )
    return dict(answer)
