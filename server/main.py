"""The ASGI app for uvicorn (``server.main:app``), configured from the environment."""

import os

from server.native import export_from_environment

# Before server.app pulls numpy (and its OpenBLAS) in: `uvicorn server.main:app` starts here.
export_from_environment()

from server.admin_key import ENV_VAR, existing_admin_key  # noqa: E402
from server.app import create_app  # noqa: E402
from server.settings import Settings  # noqa: E402

# `uvicorn server.main:app` run by hand takes the same admin key as `onelamp serve`: the
# environment's, else the one `onelamp serve` kept in the data directory (none is made here).
_admin = existing_admin_key(Settings().data_dir)
if _admin is not None:
    os.environ[ENV_VAR] = _admin.secret

app = create_app()
