"""``/console``: the console's static files, shipped inside this package.

The console is a plain-ES-module page that talks to the public ``/v1`` API with the key the
user signs in with; these routes only serve its files. Every file is read once, at import,
into an allow-list keyed by its path under ``static/``, so a request can name nothing else (no
path is ever joined to the file system). Each answer carries a strict Content-Security-Policy
(no inline script or style, nothing from another origin), ``X-Frame-Options: DENY`` and
``nosniff``, and an ETag so a reload revalidates instead of downloading again.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from importlib import resources
from importlib.abc import Traversable

from fastapi import APIRouter, Depends, Request, Response
from fastapi.responses import RedirectResponse

from server.api.deps import limit_public
from server.errors import NotFound

#: The console's routes (the route-table test allow-lists them as public: static files only).
PATHS = frozenset({"/console", "/console/{asset:path}"})

CONTENT_SECURITY_POLICY = "; ".join(
    (
        "default-src 'self'",
        "script-src 'self'",
        "style-src 'self'",
        "img-src 'self' blob:",
        "connect-src 'self'",
        "font-src 'self'",
        "object-src 'none'",
        "base-uri 'none'",
        "form-action 'none'",
        "frame-ancestors 'none'",
    )
)

SECURITY_HEADERS = {
    "Content-Security-Policy": CONTENT_SECURITY_POLICY,
    "X-Frame-Options": "DENY",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "Cross-Origin-Opener-Policy": "same-origin",
    "Cross-Origin-Resource-Policy": "same-origin",
}

_MEDIA_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".svg": "image/svg+xml",
    ".txt": "text/plain; charset=utf-8",
}


@dataclass(frozen=True)
class Asset:
    """One static file: its bytes, media type and strong ETag."""

    body: bytes
    media_type: str
    etag: str


def _walk(folder: Traversable, prefix: str) -> dict[str, Asset]:
    """The servable files under ``folder``, recursively, keyed by ``prefix`` + their path."""
    found: dict[str, Asset] = {}
    for entry in folder.iterdir():
        name = f"{prefix}{entry.name}"
        if entry.is_dir():
            found.update(_walk(entry, f"{name}/"))
            continue
        suffix = "." + entry.name.rsplit(".", 1)[-1] if "." in entry.name else ""
        media = _MEDIA_TYPES.get(suffix)
        if media is None:  # only the kinds of file the console is made of are served
            continue
        body = entry.read_bytes()
        found[name] = Asset(body, media, f'"{hashlib.sha256(body).hexdigest()[:32]}"')
    return found


def load_assets() -> dict[str, Asset]:
    """Read the console's files.

    Returns
    -------
    dict of str to Asset
        Every file of a served kind (``_MEDIA_TYPES``) under the package's ``static/``
        folder, by its path relative to it (``"js/app.js"``).
    """
    return _walk(resources.files("server.console") / "static", "")


ASSETS = load_assets()

router = APIRouter(tags=["console"], dependencies=[Depends(limit_public)])


@router.api_route("/console", methods=["GET", "HEAD"], include_in_schema=False)
def console_root() -> Response:
    """Redirect to ``/console/``, against which the page's relative module URLs resolve."""
    return RedirectResponse("/console/", status_code=308, headers=SECURITY_HEADERS)


@router.api_route("/console/{asset:path}", methods=["GET", "HEAD"], include_in_schema=False)
def console_asset(asset: str, request: Request) -> Response:
    """Serve one of the console's files.

    Parameters
    ----------
    asset : str
        The path under ``/console/``; empty for the page itself.
    request : Request
        Its ``If-None-Match`` is answered 304 when it names the file's ETag.

    Returns
    -------
    Response
        The file with the security headers, or 304.

    Raises
    ------
    NotFound
        For any path that is not one of the files (a problem response, 404).
    """
    found = ASSETS.get(asset or "index.html")
    if found is None:
        raise NotFound("No such console file.")
    headers = {**SECURITY_HEADERS, "ETag": found.etag, "Cache-Control": "no-cache"}
    if found.etag in {t.strip() for t in request.headers.get("if-none-match", "").split(",")}:
        return Response(status_code=304, headers=headers)
    return Response(found.body, media_type=found.media_type, headers=headers)
