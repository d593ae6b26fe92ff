"""Server answers as the contract shapes them (``openapi.yaml``), for fake transports.

Every field the server always sends is present, so the client's models (which require them,
``tests/client/test_client_contract.py``) parse these the way they parse a real answer.
"""

from __future__ import annotations

from typing import Any


def locate_answer(position: dict[str, Any], algorithm: str, **fields: Any) -> dict[str, Any]:
    """A ``POST /v1/locate`` answer at ``position`` by ``algorithm``; ``fields`` override."""
    return {
        "position": {"frame": "building:lab", "unit": "m", **position},
        "level": {"ordinal": 0, "short_name": "G"},
        "heading_deg": None,
        "accuracy": {"horizontal_m": 0.01, "vertical_m": 0.02, "confidence": 0.95},
        "covariance": None,
        "algorithm": algorithm,
        "mode": "best",
        "lamps": [],
        "timing_ms": {"total": 1.0},
        "lamp_db_version": "v1",
        "request_id": "req-1",
        **fields,
    }


def estimate(position: dict[str, Any], algorithm: str, **fields: Any) -> dict[str, Any]:
    """One entry of ``estimates``."""
    return {
        "algorithm": algorithm,
        "mode": "best",
        "position": {"frame": "building:lab", "unit": "m", **position},
        "accuracy": {"horizontal_m": 0.01, "confidence": 0.95},
        **fields,
    }


def import_report(rows: list[dict[str, Any]], created: int = 0, updated: int = 0) -> dict[str, Any]:
    """A ``POST …/lamps:import`` answer."""
    return {"created": created, "updated": updated, "rows": rows, "lamp_db_version": "v2"}
