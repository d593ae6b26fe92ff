"""The pages the problem ``type`` URIs resolve to: ``GET /problems`` and ``/problems/{slug}``.

Every problem the service answers has ``type: "/problems/<slug>"``, a relative reference
(RFC 9457 section 3.1.1) that resolves against the service's own origin. These routes serve,
without a key and without reaching any other host, one HTML page per type saying when the
service answers it and what the client can do (docs/api.md#problem-types). ``CATALOGUE`` is
the one list of types; ``tests/api/test_problem_types.py`` walks every slug the code emits and
checks that it is here and that docs/api.md lists the same types.
"""

from __future__ import annotations

from dataclasses import dataclass
from html import escape as _escape

from fastapi import FastAPI
from fastapi.responses import HTMLResponse

from server.api.policy import route_policy
from server.errors import NotFound

PROBLEMS_PATH = "/problems"


def escape(text: str) -> str:
    """Text for an HTML element's content (quotes stay readable; no attribute takes it)."""
    return _escape(text, quote=False)


# Nothing on these pages is fetched from anywhere, and no one may frame them.
_HEADERS = {
    "Content-Security-Policy": "default-src 'none'; frame-ancestors 'none'",
    "X-Content-Type-Options": "nosniff",
    "Cache-Control": "public, max-age=3600",
}


@dataclass(frozen=True)
class ProblemType:
    """One problem type: its HTTP status, a short name, when it is answered, what to do."""

    status: int
    title: str
    when: str
    remedy: str


CATALOGUE: dict[str, ProblemType] = {
    "bad-request": ProblemType(
        400,
        "Bad request",
        "A multipart upload cannot be parsed. Malformed JSON is a validation-error instead.",
        "Send a well-formed multipart/form-data body with the parts the route documents.",
    ),
    "unauthorized": ProblemType(
        401,
        "Missing or invalid API key",
        "The request has no X-API-Key header, or its key is unknown, malformed or revoked. "
        "The answer carries WWW-Authenticate.",
        "Send a valid key in X-API-Key. 'onelamp admin-key' prints the admin key; "
        "'onelamp keys create' issues others.",
    ),
    "forbidden": ProblemType(
        403,
        "Forbidden",
        "The key lacks the route's scope (locate, survey or admin), or a building-scoped key "
        "writes something no building owns.",
        "Use a key with the scope the route names, or an unscoped key.",
    ),
    "not-found": ProblemType(
        404,
        "Not found",
        "No such building (or one a building-scoped key may not reach), level, lamp, camera, "
        "key, calibration, problem type or route.",
        "Check the identifiers in the path; list the collection to see what exists.",
    ),
    "unknown-lamp": ProblemType(
        404,
        "No such lamp in the building",
        "An observation's lamp_id, or the lamp its decoded signal names, is not a lamp of the "
        "building.",
        "Check the building's lamps, or omit lamp_id and send the signal to be identified.",
    ),
    "method-not-allowed": ProblemType(
        405,
        "Method not allowed",
        "The path exists, the method does not.",
        "Use a method the route documents (the Allow header lists them).",
    ),
    "not-acceptable": ProblemType(
        406,
        "Not acceptable",
        "The representation the Accept header asks for cannot be produced.",
        "Accept one of the media types the route documents.",
    ),
    "request-timeout": ProblemType(
        408,
        "Request timeout",
        "The body did not arrive in time, or arrived too slowly; the connection is closed.",
        "Send the whole body promptly; retry on a new connection.",
    ),
    "already-exists": ProblemType(
        409,
        "Already exists",
        "A create names an id that is taken.",
        "Choose another id, or update the existing resource with If-Match.",
    ),
    "conflict": ProblemType(
        409,
        "Conflict",
        "The write conflicts with the current state (a race the database caught); nothing was "
        "written.",
        "Read the resource again and retry the write.",
    ),
    "ambiguous-lamp": ProblemType(
        409,
        "The signal matches more than one lamp",
        "A decoded signal matches more than one lamp of the building (candidates lists them).",
        "Give the lamps distinct signals, or name the lamp_id in the observation.",
    ),
    "stale-sequence": ProblemType(
        409,
        "The epoch's sequence number is not the next",
        "A track epoch's sequence is not the track's last plus one (a retry, or another "
        "writer got there first).",
        "Read the track and send the next sequence number.",
    ),
    "idempotency-in-progress": ProblemType(
        409,
        "A request with this Idempotency-Key is in progress",
        "A retry arrived while the first attempt with that Idempotency-Key still runs.",
        "Retry after the Retry-After seconds with the same key.",
    ),
    "idempotency-response-lost": ProblemType(
        409,
        "The request was applied; its response was not recorded",
        "The first attempt's write landed but its answer could not be stored; it is not re-run.",
        "Read the resource to see its state.",
    ),
    "idempotency-not-replayable": ProblemType(
        409,
        "The request was applied; its response is shown only once",
        "The first attempt's answer held a secret (a new key's), which is never stored.",
        "Revoke that key if its secret was lost, and create another.",
    ),
    "precondition-failed": ProblemType(
        412,
        "The resource changed (If-Match)",
        "If-Match names an ETag the resource no longer has: someone else wrote it first.",
        "GET the resource, apply the change to what it is now, and send its new ETag.",
    ),
    "payload-too-large": ProblemType(
        413,
        "Request body too large",
        "A body, upload, image or import is beyond its limit.",
        "Send less: a smaller image, fewer rows per import (the API guide lists the bounds).",
    ),
    "unsupported-media-type": ProblemType(
        415,
        "Unsupported media type",
        "A Content-Type, or an image type, the route does not take.",
        "Send one of the media types the route documents.",
    ),
    "validation-error": ProblemType(
        422,
        "Invalid request",
        "The body, a parameter or a header fails validation; errors[] lists each field.",
        "Fix the fields errors[] names (loc is the path to each).",
    ),
    "insufficient-inputs": ProblemType(
        422,
        "Insufficient inputs for the algorithm",
        "The requested algorithm lacks what it needs; algorithm and missing name it.",
        "Send what missing lists, or ask for algorithm auto.",
    ),
    "no-fix": ProblemType(
        422,
        "No algorithm produced a position",
        "Every algorithm that could run failed; failed[] gives each reason.",
        "Read failed[]: usually more lamps in view, or a calibrated camera, are needed.",
    ),
    "undecodable-frame": ProblemType(
        422,
        "No lamp or no readable signal",
        "A frame shows no lamp, or no readable signal; or a reference frame lacks the lamp or "
        "its beacon.",
        "Point the camera at a lamp, shorten the exposure, and check the camera profile.",
    ),
    "import-rejected": ProblemType(
        422,
        "Lamp import rejected; nothing was written",
        "A lamp import has invalid rows; rows reports every row.",
        "Fix the rows marked error and import again ('onelamp lamps template' prints a CSV).",
    ),
    "calibration-rejected": ProblemType(
        422,
        "The views cannot calibrate the camera",
        "Calibration views or frames cannot calibrate the camera; reasons says why.",
        "Send more, or more varied, views of the target.",
    ),
    "no-georeference": ProblemType(
        422,
        "The building has no georeference",
        "A WGS84 conversion or export for a building without a georeference.",
        "Set the building's georeference first ('onelamp georeference set').",
    ),
    "epoch-out-of-order": ProblemType(
        422,
        "Time stamps go back before the track's",
        "A track epoch holds time stamps before the track's last.",
        "Send epochs in time order.",
    ),
    "idempotency-key-reused": ProblemType(
        422,
        "Idempotency-Key reused for a different request",
        "The same Idempotency-Key came with another method, path or body.",
        "Use a new key for a new request.",
    ),
    "precondition-required": ProblemType(
        428,
        "If-Match is required",
        "An update or delete came without If-Match.",
        "Send If-Match with the ETag last read (or * to overwrite).",
    ),
    "rate-limited": ProblemType(
        429,
        "Too many requests",
        "A rate limit of the key or the client is spent.",
        "Wait the Retry-After seconds.",
    ),
    "client-closed-request": ProblemType(
        499,
        "Client closed the request",
        "The client disconnected before its body arrived. It is logged; no client receives it.",
        "Nothing: the client had already gone.",
    ),
    "internal-error": ProblemType(
        500,
        "Internal error",
        "An unexpected error. It is logged with the request id.",
        "Report the request_id to the operator.",
    ),
    "overloaded": ProblemType(
        503,
        "The server is at capacity",
        "The worker's CPU pool or request slots stayed full past the queueing budget.",
        "Wait the Retry-After seconds, and send fewer requests at once.",
    ),
    "service-unavailable": ProblemType(
        503,
        "Service temporarily unavailable",
        "The database does not answer; nothing was written.",
        "Wait the Retry-After seconds and retry.",
    ),
    "not-ready": ProblemType(
        503,
        "Not ready",
        "/readyz: the service cannot serve (the database is down).",
        "Route traffic to another replica until it is ready.",
    ),
    "not-live": ProblemType(
        503,
        "Not live",
        "/healthz: every request slot has been stuck for ONELAMP_LIVENESS_STALL_S.",
        "Restart the replica.",
    ),
    "http-error": ProblemType(
        0,
        "HTTP error",
        "Any other HTTP status the framework raises; status gives it.",
        "Read status and detail.",
    ),
}


def _page(title: str, body: str) -> HTMLResponse:
    html = (
        '<!doctype html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{escape(title)} · OneLamp</title></head><body>\n{body}\n</body></html>\n"
    )
    return HTMLResponse(html, headers=_HEADERS)


def _describe(slug: str, problem: ProblemType) -> str:
    status = str(problem.status) if problem.status else "any other"
    return (
        f"<h1>{escape(problem.title)}</h1>\n"
        f'<p><code>type: "{PROBLEMS_PATH}/{escape(slug)}"</code>, HTTP status {status}.</p>\n'
        f"<h2>When</h2>\n<p>{escape(problem.when)}</p>\n"
        f"<h2>What to do</h2>\n<p>{escape(problem.remedy)}</p>\n"
        "<p>Every problem is RFC 9457 <code>application/problem+json</code> with "
        "<code>type</code>, <code>title</code>, <code>status</code>, <code>detail</code> "
        "(this request's reason) and <code>request_id</code> (as in the server's logs). "
        f'<a href="{PROBLEMS_PATH}">All problem types</a>.</p>'
    )


def install_problem_pages(app: FastAPI) -> None:
    """Serve the problem type pages on ``app`` (public, outside the versioned API)."""

    @route_policy(scope="public")
    async def problem_index() -> HTMLResponse:
        rows = "\n".join(
            f'<tr><td>{p.status or "any"}</td><td><a href="{PROBLEMS_PATH}/{slug}">'
            f"{slug}</a></td><td>{escape(p.title)}</td></tr>"
            for slug, p in CATALOGUE.items()
        )
        return _page(
            "Problem types",
            "<h1>Problem types</h1>\n<table><tr><th>status</th><th>type</th><th>title</th></tr>\n"
            f"{rows}\n</table>",
        )

    @route_policy(scope="public")
    async def problem_page(slug: str) -> HTMLResponse:
        problem = CATALOGUE.get(slug)
        if problem is None:
            raise NotFound(f"No problem type '{slug}'; {PROBLEMS_PATH} lists them all.")
        return _page(problem.title, _describe(slug, problem))

    app.add_api_route(PROBLEMS_PATH, problem_index, methods=["GET"], include_in_schema=False)
    app.add_api_route(
        PROBLEMS_PATH + "/{slug}", problem_page, methods=["GET"], include_in_schema=False
    )
