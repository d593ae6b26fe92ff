"""The ASGI app for uvicorn (``server.main:app``), configured from the environment."""

from server.native import export_from_environment

# Before server.app pulls numpy (and its OpenBLAS) in: `uvicorn server.main:app` starts here.
export_from_environment()

from server.app import create_app  # noqa: E402

app = create_app()
