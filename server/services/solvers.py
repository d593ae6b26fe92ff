"""The service's view of the positioning registry: what a request lacks, and one way to solve.

Which algorithms a request tries, in which order, is :mod:`server.positioning.policy`'s.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from server.positioning import registry
from server.positioning.types import ChenCalibration, Lamp, Observation, PoseEstimate
from server.positioning.uncertainty import horizontal_radius

if TYPE_CHECKING:
    from server.services.locate import LocateContext

__all__ = ["horizontal_radius", "missing_inputs", "solve", "solve_multi"]

# The registry's input names, as a request author would recognise them.
_WORDING = {
    "center": "center_px",
    "ellipse": "ellipse",
    "diameter": "the lamp's diameter_m",
    "beacon": "beacon_px",
    "beacon_offset": "the lamp's beacon",
    "orientation": "orientation",
    "rss": "rss",
    "rss_model": "the lamp's rss_model",
    "receiver_height": "receiver_height_m",
    "several_lamps": "two or more identified lamps",
    "lamp_triangle": "three lamps not in a line",
}


def _word(name: str, ctx: LocateContext) -> str:
    if name == "calibration":
        if ctx.camera_id is None:
            return "a calibration (send camera_id, not an inline camera)"
        return f"a calibration for camera '{ctx.camera_id}'"
    return _WORDING.get(name, name)


def missing_inputs(
    name: str,
    obs: Observation,
    lamp: Lamp,
    ctx: LocateContext,
    calibration: ChenCalibration | None,
) -> list[str]:
    """What ``name`` would need that this request or the lamp database does not give."""
    have = registry.available_inputs(
        obs,
        lamp,
        calibration=calibration,
        R_wc=ctx.R_wc,
        receiver_height=ctx.receiver_height_m,
    )
    words = []
    for item in registry.missing_inputs(name, have):
        alternatives = [
            " and ".join(_word(n, ctx) for n in alt.split("+")) for alt in item.split(" or ")
        ]
        words.append(" or ".join(alternatives))
    return words


def solve(
    name: str,
    obs: Observation,
    lamp: Lamp,
    ctx: LocateContext,
    calibration: ChenCalibration | None,
) -> PoseEstimate:
    """Run one algorithm in the request's mode; failures come back as ``ok=False``."""
    return registry.solve(
        name,
        obs,
        lamp,
        ctx.camera,
        R_wc=ctx.R_wc,
        calibration=calibration,
        receiver_height=ctx.receiver_height_m,
        sigmas=ctx.sigmas,
        mode=ctx.mode,
        scale_with_height=ctx.options.get("scale_with_height"),
        imu_derotation=ctx.options.get("imu_derotation"),
    )


def solve_multi(pairs: list[tuple[Observation, Lamp]], ctx: LocateContext) -> PoseEstimate:
    """One pose from several lamps of one frame (the project's own ``multi-lamp``)."""
    return registry.solve_multi(pairs, ctx.camera, R_wc=ctx.R_wc, sigmas=ctx.sigmas)
