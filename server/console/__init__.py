"""The OneLamp console: a web page served by the service at ``/console`` (static files only;
every call it makes is to the public ``/v1`` API)."""

from server.console.router import PATHS, router

__all__ = ["PATHS", "router"]
