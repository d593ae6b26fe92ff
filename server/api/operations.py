"""Wiring of the reliability, security and observability features into the app.

``create_app`` calls :func:`install_state` (per-app state and routers) and adds the two
middlewares; :func:`document` completes the OpenAPI document with what every operation can
answer because of them (429, 503, 400/413/415 for bodies, ``Idempotency-Key`` on POSTs), so
the contract states the truth and the fuzzer can hold the app to it.
"""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI

from server.api.concurrency import CpuPools, RequestSlots
from server.api.policy import RETRY_SAFE, RoutePolicies
from server.api.ratelimit import RateLimiter
from server.api.routes import metrics as metrics_routes
from server.api.routes import ping, privacy
from server.observability.logs import register_secret
from server.services.fix_spool import FixSpool
from server.services.fixlog import FixBacklog, PolicyCache, use_device_key
from server.services.idempotency import MAX_KEY_LENGTH
from server.services.resilience import Fallbacks
from server.settings import Settings

log = logging.getLogger("onelamp.fixlog")

# Routes that need no key (the route-table test allows exactly these).
PUBLIC_PATHS = (
    frozenset({"/healthz", "/readyz", "/metrics", "/docs", "/docs/assets", "/openapi.json"})
    | {"/console", "/console/{asset:path}"}  # the console's static files (server/console)
    | {
        "/problems",
        "/problems/{slug}",
    }  # what each problem type means (server/api/problem_types.py)
)


def install_state(app: FastAPI, settings: Settings) -> None:
    app.state.rate_limiter = RateLimiter(settings)
    app.state.cpu_pools = CpuPools(settings)
    app.state.request_slots = RequestSlots(settings)
    app.state.fallbacks = Fallbacks(settings.db_outage_grace_s)
    app.state.fix_policies = PolicyCache()
    use_device_key(settings)
    app.state.fix_backlog = FixBacklog(settings.fix_log_backlog)
    if settings.admin_key is not None:
        register_secret(settings.admin_key.get_secret_value())


def start(app: FastAPI) -> None:
    """At start-up: the worker's outage backlog is spooled in the data directory, and takes
    over what stopped workers of this database left there (server/services/fix_spool.py)."""
    settings: Settings = app.state.settings
    backlog: FixBacklog = app.state.fix_backlog
    if backlog.capacity == 0:
        return
    backlog.spool = FixSpool(settings.data_dir, settings.resolved_database_url)
    recovered = backlog.recover()
    if recovered:
        log.warning(
            "fix log: took over %d fix(es) a stopped worker held from a database outage; "
            "they are written once fixes are logged again",
            recovered,
        )


def routers(settings: Settings) -> list[Any]:
    out = [ping.router, privacy.router]
    if settings.metrics_enabled:
        out.append(metrics_routes.router)
    return out


def shutdown(app: FastAPI) -> None:
    limiter = getattr(app.state, "rate_limiter", None)
    if limiter is not None:
        limiter.close()
    backlog = getattr(app.state, "fix_backlog", None)
    if backlog is not None and (left := backlog.abandon()):
        if backlog.spool is not None:
            log.warning(
                "fix log: %d fix(es) from a database outage left in %s for the next start",
                left,
                backlog.spool.path,
            )
        else:
            log.warning("fix log: stopped holding fixes answered during a database outage (lost)")


_RETRY_AFTER = {
    "Retry-After": {
        "description": "Seconds to wait before retrying.",
        "schema": {"type": "integer", "minimum": 1},
    }
}


def _problem(description: str, retry_after: bool = False) -> dict[str, Any]:
    out: dict[str, Any] = {
        "description": description,
        "content": {
            "application/problem+json": {"schema": {"$ref": "#/components/schemas/Problem"}}
        },
    }
    if retry_after:
        out["headers"] = dict(_RETRY_AFTER)
    return out


# The reads that answer an ETag (the resource's version, for If-Match on its writes), and so
# answer 304 to an If-None-Match that matches it (server/api/conditional.py). A test checks
# that each really sends one.
ETAG_READS = frozenset({"getBuilding", "getLevel", "getLamp", "getCamera", "getPrivacy"})

_ETAG = {
    "ETag": {
        "description": "The resource's version: send it as If-Match to change the resource, "
        "or as If-None-Match to be answered 304 while it has not changed.",
        "schema": {"type": "string"},
    }
}


def _document_etag(op: dict[str, Any]) -> None:
    resp = op.setdefault("responses", {})
    ok = resp.get("200")
    if ok is not None:
        ok.setdefault("headers", {}).update(_ETAG)
    resp.setdefault("304", {"description": "Not modified: If-None-Match matched the ETag"})
    params = op.setdefault("parameters", [])
    if not any(p.get("name") == "If-None-Match" for p in params):
        params.append(
            {
                "name": "If-None-Match",
                "in": "header",
                "required": False,
                "description": "ETags (or *): answered 304 without a body when one matches.",
                "schema": {"type": "string", "maxLength": 1000},
            }
        )


def document(doc: dict[str, Any], policies: RoutePolicies) -> dict[str, Any]:
    """Add the responses and headers the middlewares and dependencies give every operation,
    and the key scope each needs (its security requirement), as the routes' policies say
    (server/api/policy.py)."""
    for path, ops in doc.get("paths", {}).items():
        for method, op in ops.items():
            if method not in ("get", "post", "put", "patch", "delete"):
                continue
            if method == "get" and op.get("operationId") in ETAG_READS:
                _document_etag(op)
            resp = op.setdefault("responses", {})
            if path.startswith("/v1/"):
                resp.setdefault(
                    "429",
                    _problem(
                        "The key's rate limit for this scope, or the client address's failed "
                        "authentications, are used up",
                        True,
                    ),
                )
                resp.setdefault(
                    "503",
                    _problem("The database or the worker's CPU pool is unavailable", True),
                )
            if "requestBody" in op:
                resp.setdefault("400", _problem("The body could not be parsed"))
                resp.setdefault("413", _problem("Request body too large"))
                resp.setdefault("415", _problem("Unsupported media type"))
            policy = policies.for_operation(path, method)
            if policy.key_scope is not None and "security" in op:
                # The scope the key must hold: an OpenAPI 3.1 security requirement's roles.
                op["security"] = [{name: [policy.key_scope] for name in r} for r in op["security"]]
            if method == "post" and policy.pure:
                op[RETRY_SAFE] = True
            elif method == "post" and path.startswith("/v1/"):
                params = op.setdefault("parameters", [])
                if not any(p.get("name") == "Idempotency-Key" for p in params):
                    params.append(
                        {
                            "name": "Idempotency-Key",
                            "in": "header",
                            "required": False,
                            "description": "Makes a retried POST safe: the first answer is "
                            "stored and replayed (Idempotent-Replayed: true) for the same key "
                            "and request; the same key with another request is 422.",
                            "schema": {
                                "type": "string",
                                "minLength": 1,
                                "maxLength": MAX_KEY_LENGTH,
                                "pattern": "^[ -~]+$",
                            },
                        }
                    )
                resp.setdefault(
                    "409", _problem("Conflict, or a request with this Idempotency-Key is running")
                )
                resp.setdefault("422", _problem("Invalid request"))
    return doc
