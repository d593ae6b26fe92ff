"""Which algorithms a request tries, and in which order: the one place this rule lives.

The service's ``auto`` answers with the first candidate that succeeds, ``all`` runs every one
(answering with ``auto``'s choice), a named algorithm is the only candidate. The order, per
lamp:

1. ``beacon-linear`` when the camera has a Chen calibration (it measured this camera's optical
   centre);
2. ``fused-range`` (conic pose with its range fused with the photodiode's);
3. ``conic-pose`` with the IMU;
4. the papers' methods, ``beacon-linear``, ``ellipse-pinhole``, ``rss-aoa``;
5. ``conic-pose`` from the outline alone (no IMU) last: its tilt from a small, nearly circular
   outline is poorly conditioned.

Before any lamp on its own, a frame with two or more identified lamps is solved as a whole
(``multi-lamp``). Paper mode leaves out the project's own methods (:data:`.registry.PROJECT_OWN`).
Candidates are not filtered by the inputs: the caller checks each with
:func:`.registry.missing_inputs`, so a refusal can name what every candidate lacked.
"""

from __future__ import annotations

from collections.abc import Collection

from .registry import MULTI_LAMP_ALGORITHMS, PROJECT_OWN

MODES: tuple[str, ...] = ("paper", "best")
"""The modes, as the API names them: the papers' methods as written, or with the improvements."""

CHOICES: tuple[str, ...] = ("auto", "all")
"""Requested values that let the policy choose (every other value names one algorithm)."""

_PER_LAMP: tuple[str, ...] = (
    "fused-range",
    "conic-pose",
    "beacon-linear",
    "ellipse-pinhole",
    "rss-aoa",
)


def frame_candidates(requested: str, mode: str, lamp_count: int) -> tuple[str, ...]:
    """The algorithms that solve a whole frame at once, tried before any single lamp.

    Parameters
    ----------
    requested : str
        ``"auto"``, ``"all"`` or an algorithm name.
    mode : str
        One of :data:`MODES`.
    lamp_count : int
        How many lamps the request identified.

    Returns
    -------
    tuple of str
        ``("multi-lamp",)`` when it applies, else empty.
    """
    if lamp_count < 2 or mode == "paper":
        return ()
    if requested in CHOICES or requested in MULTI_LAMP_ALGORITHMS:
        return tuple(sorted(MULTI_LAMP_ALGORITHMS))
    return ()


def lamp_candidates(
    requested: str, mode: str, *, orientation: bool, calibration: bool
) -> tuple[str, ...]:
    """The single-lamp algorithms to try for one lamp, best first.

    Parameters
    ----------
    requested : str
        ``"auto"``, ``"all"`` or an algorithm name.
    mode : str
        One of :data:`MODES`.
    orientation : bool
        Whether the request gives the IMU orientation.
    calibration : bool
        Whether a Chen calibration exists for this camera and lamp.

    Returns
    -------
    tuple of str
        The ordered candidates; a named single-lamp algorithm is its own only candidate, a
        frame algorithm (``multi-lamp``) has none here.
    """
    if requested in MULTI_LAMP_ALGORITHMS:
        return ()
    if requested not in CHOICES:
        return (requested,)
    order = list(_PER_LAMP)
    if calibration:
        order.remove("beacon-linear")
        order.insert(0, "beacon-linear")
    if not orientation:
        order.remove("conic-pose")
        order.append("conic-pose")
    if mode == "paper":
        order = [name for name in order if name not in PROJECT_OWN]
    return tuple(order)


def candidates(requested: str, mode: str, inputs: Collection[str]) -> tuple[str, ...]:
    """Every candidate for inputs named in :mod:`.registry`'s vocabulary, frame ones first.

    Parameters
    ----------
    requested : str
        ``"auto"``, ``"all"`` or an algorithm name.
    mode : str
        One of :data:`MODES`.
    inputs : collection of str
        What is present (``orientation``, ``calibration`` and ``several_lamps`` decide the
        order; see :func:`.registry.available_inputs`).

    Returns
    -------
    tuple of str
        :func:`frame_candidates` followed by :func:`lamp_candidates`.
    """
    lamps = 2 if "several_lamps" in inputs else 1
    return frame_candidates(requested, mode, lamps) + lamp_candidates(
        requested,
        mode,
        orientation="orientation" in inputs,
        calibration="calibration" in inputs,
    )
