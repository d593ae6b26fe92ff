"""Prometheus metrics of the service.

With several uvicorn workers, ``onelamp serve`` points ``PROMETHEUS_MULTIPROC_DIR`` at a fresh
directory before the workers start; every worker then writes its samples there and
``/metrics`` (answered by whichever worker) aggregates all of them (prometheus_client's
multiprocess mode). Only counters and histograms are used, which that mode sums exactly.
Without the variable (one worker, tests) the process' own registry is served.

PromQL for the rates the issue asks for:
- request rate per route: ``sum by (route) (rate(onelamp_http_requests_total[5m]))``
- p95 latency per route: ``histogram_quantile(0.95, sum by (le, route)
  (rate(onelamp_http_request_duration_seconds_bucket[5m])))``
- no-fix rate: ``sum(rate(onelamp_locate_requests_total{outcome!="fix"}[5m])) /
  sum(rate(onelamp_locate_requests_total[5m]))``
"""

from __future__ import annotations

import os

from prometheus_client import (
    CONTENT_TYPE_LATEST,
    REGISTRY,
    CollectorRegistry,
    Counter,
    Histogram,
    generate_latest,
)

LATENCY_BUCKETS = (
    0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0,
)  # fmt: skip

HTTP_REQUESTS = Counter(
    "onelamp_http_requests",
    "HTTP requests answered, by route template, method and status code.",
    ["method", "route", "status"],
)
HTTP_LATENCY = Histogram(
    "onelamp_http_request_duration_seconds",
    "Time from the request's arrival to the end of its response, by route template and "
    "status class (2xx, 4xx, 5xx).",
    ["method", "route", "status_class"],
    buckets=LATENCY_BUCKETS,
)
LOCATE_REQUESTS = Counter(
    "onelamp_locate_requests",
    "Locate requests by path (features or frame) and outcome: 'fix' or the problem's slug "
    "(no-fix, insufficient-inputs, unknown-lamp, ambiguous-lamp, undecodable-frame, ...).",
    ["path", "outcome"],
)
FIXES = Counter(
    "onelamp_fixes",
    "Positions answered, by the algorithm of the answered estimate.",
    ["algorithm", "mode"],
)
NO_FIX = Counter(
    "onelamp_no_fix",
    "Locate requests that produced no position after the lamps were identified "
    "(no-fix or insufficient-inputs).",
    ["path"],
)
DECODE_FAILURES = Counter(
    "onelamp_decode_failures",
    "Frames with no lamp or no readable signal (undecodable-frame).",
    ["path"],
)
STALE_ANSWERS = Counter(
    "onelamp_stale_lamp_db_answers",
    "Locate answers served from the lamp cache while the database did not answer.",
)
RATE_LIMITED = Counter(
    "onelamp_rate_limited", "Requests refused with 429, by route scope.", ["scope"]
)
OVERLOAD_REJECTIONS = Counter(
    "onelamp_overload_rejections",
    "Requests refused with 503 because a CPU pool of the worker was full.",
    ["pool"],
)
DB_UNAVAILABLE = Counter(
    "onelamp_db_unavailable", "Requests answered 503 because the database did not answer."
)
FIX_LOG_LOST = Counter(
    "onelamp_fix_log_lost",
    "Fixes of buildings that may log them that never reached the fix log: the worker's outage "
    "backlog was full, it shut down holding them without a spool, the write failed, or a "
    "spooled line could not be read.",
    ["reason"],
)
FIX_LOG_RECOVERED = Counter(
    "onelamp_fix_log_recovered",
    "Held fixes a worker took over at start-up from the outage spool of a worker that had "
    "stopped or crashed (server/services/fix_spool.py).",
)
ABANDONED = Counter(
    "onelamp_abandoned_requests",
    "Requests dropped because their client had left, by path and the stage they reached "
    "(before-decode, before-vision, before-locate, ...).",
    ["path", "stage"],
)
IDEMPOTENT_REPLAYS = Counter(
    "onelamp_idempotent_replays", "POSTs answered from a stored Idempotency-Key response."
)


def render() -> tuple[bytes, str]:
    """The exposition text of every worker (multiprocess) or of this process."""
    if os.environ.get("PROMETHEUS_MULTIPROC_DIR"):
        from prometheus_client import multiprocess

        registry = CollectorRegistry()
        multiprocess.MultiProcessCollector(registry)
        return generate_latest(registry), CONTENT_TYPE_LATEST
    return generate_latest(REGISTRY), CONTENT_TYPE_LATEST
