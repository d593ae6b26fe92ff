"""Which install profile a command needs, and the one-line message when it is not installed.

``pip install onelamp`` is the SDK; the ``server`` extra adds the service, the ``lab`` extra the
simulator and evaluator (pyproject ``[project.optional-dependencies]``). A command of an extra
checks for the modules that extra installs before it imports any of them, so a missing extra
is one line naming it rather than a traceback.
"""

from __future__ import annotations

import importlib.util

#: Modules each extra installs that its commands import (a sample: one missing is enough).
EXTRA_MODULES: dict[str, tuple[str, ...]] = {
    "server": ("fastapi", "uvicorn", "sqlalchemy", "alembic", "scipy", "cv2"),
    "lab": ("numpy", "cv2", "matplotlib"),
}


def missing_extra(extra: str, command: str) -> str | None:
    """The message for ``command`` when ``extra`` is not installed, else None.

    Parameters
    ----------
    extra : str
        A key of :data:`EXTRA_MODULES`.
    command : str
        The command as the user typed it, e.g. ``"onelamp serve"``.

    Returns
    -------
    str or None
        One line naming the extra and how to install it, or None when it is installed.
    """
    absent = [name for name in EXTRA_MODULES[extra] if importlib.util.find_spec(name) is None]
    if not absent:
        return None
    return (
        f"{command} needs the '{extra}' extra ({', '.join(absent)} not installed): "
        f"pip install 'onelamp[{extra}]'"
    )


def require_extra(extra: str, command: str) -> None:
    """Stop ``command`` with :func:`missing_extra`'s message (exit status 1) when ``extra`` is
    not installed; return when it is."""
    message = missing_extra(extra, command)
    if message is not None:
        import typer  # the CLI's own dependency; this runs only inside a command

        typer.echo(message, err=True)
        raise typer.Exit(1)
