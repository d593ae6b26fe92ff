"""Set a data set's scenario up on a server through the admin API (``onelamp eval --setup``).

Idempotent: each building, level, lamp and camera of ``scenario.json`` is created when
missing, reused when the stored record already says what the scenario says, and replaced
(``PUT``/``PATCH`` with ``If-Match: *``) when it differs. Reusing matters: every lamp write
bumps the building's ``lamp_db_version`` and so empties the server's lamp cache.

A Chen calibration (``POST /v1/calibrations`` with the scenario's ``calibration``
references) is posted on every set-up: a calibration is a computation on its references, the
server uses the newest one per (lamp, camera), so posting the same references again leaves
the same state, and it guarantees the calibration belongs to this data set's lamps.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any

from client._client import OneLampClient
from client.errors import AlreadyExistsError, NotFoundError
from client.models import Calibration, RssFitReport

__all__ = [
    "SetupAction",
    "SetupReport",
    "calibrate",
    "fit_rss_survey",
    "matches",
    "setup_scenario",
]


@dataclass(frozen=True)
class SetupAction:
    """What set-up did to one resource.

    Attributes
    ----------
    kind : {"building", "level", "lamp", "camera", "calibration"}
    name : str
        The resource's id (a level's ordinal, a calibration's lamp).
    action : {"created", "reused", "replaced", "calibrated"}
    """

    kind: str
    name: str
    action: str


@dataclass(frozen=True)
class SetupReport:
    """Everything :func:`setup_scenario` did, in order."""

    actions: tuple[SetupAction, ...]
    calibration: Calibration | None = None

    def count(self, action: str) -> int:
        """How many resources got ``action``."""
        return sum(1 for a in self.actions if a.action == action)

    def summary(self) -> str:
        """One line for the console."""
        parts = [
            f"{self.count(a)} {a}"
            for a in ("created", "replaced", "reused", "calibrated")
            if self.count(a)
        ]
        return ", ".join(parts) or "nothing to do"


def matches(desired: Any, stored: Any, *, rel_tol: float = 1e-9) -> bool:
    """Whether ``stored`` says everything ``desired`` says (extra stored fields are ignored).

    Numbers are compared with a relative tolerance (the server may normalise a lamp's normal);
    ``None`` in ``desired`` matches a missing or null stored field.
    """
    if isinstance(desired, Mapping):
        if not isinstance(stored, Mapping):
            return False
        return all(
            (value is None and stored.get(key) is None)
            or (key in stored and matches(value, stored[key], rel_tol=rel_tol))
            for key, value in desired.items()
        )
    if isinstance(desired, list | tuple):
        if not isinstance(stored, list | tuple) or len(desired) != len(stored):
            return False
        return all(matches(d, s, rel_tol=rel_tol) for d, s in zip(desired, stored, strict=True))
    if isinstance(desired, bool) or isinstance(stored, bool):
        return desired is stored  # True == 1 in Python, but not in a lamp record
    is_number = isinstance(desired, int | float) and not isinstance(desired, bool)
    if is_number and isinstance(stored, int | float) and not isinstance(stored, bool):
        return math.isclose(float(desired), float(stored), rel_tol=rel_tol, abs_tol=1e-12)
    return bool(desired == stored)


def _ensure(
    kind: str,
    name: str,
    desired: Mapping[str, Any],
    get: Callable[[], Any],
    create: Callable[[], Any],
    replace: Callable[[], Any],
) -> SetupAction:
    """Create, reuse or replace one resource."""
    try:
        stored = get()
    except NotFoundError:
        try:
            create()
            return SetupAction(kind, name, "created")
        except AlreadyExistsError:  # created by someone else since the read
            replace()
            return SetupAction(kind, name, "replaced")
    if matches(desired, stored.model_dump(mode="json")):
        return SetupAction(kind, name, "reused")
    replace()
    return SetupAction(kind, name, "replaced")


def calibrate(
    client: OneLampClient,
    building_id: str,
    camera_id: str,
    calibration: Mapping[str, Any],
) -> Calibration:
    """Post one Chen calibration (``{"lamp_id", "references": [r1, r2, r3]}``)."""
    return client.create_calibration(
        building_id, str(calibration["lamp_id"]), camera_id, list(calibration["references"])
    )


def fit_rss_survey(client: OneLampClient, scenario: Mapping[str, Any]) -> list[RssFitReport]:
    """Fit and store each surveyed lamp's RSS model to ``scenario["rss_survey"]``'s rows.

    What an installer does before going live (``POST …/rss-model:fit``): the survey's readings
    carry the room's reflections, so the fitted model absorbs their average and the RSS range
    is no longer biased short by them. The lamp's model form is kept; both its constant and
    its Lambertian order are fitted. ``If-Match: *``: the survey is the newest word on it.
    """
    bid = str(scenario["building"]["building_id"])
    forms = {
        lamp["lamp_id"]: (lamp.get("rss_model") or {}).get("form", "optical")
        for lamp in scenario.get("lamps") or []
    }
    return [
        client.fit_rss_model(
            bid, lamp_id, rows, form=forms.get(lamp_id, "optical"), include_rows=False, if_match="*"
        )
        for lamp_id, rows in (scenario.get("rss_survey") or {}).items()
    ]


def setup_scenario(
    client: OneLampClient,
    scenario: Mapping[str, Any],
    *,
    calibration: bool = True,
) -> SetupReport:
    """Create or update the scenario's building, levels, lamps and camera, then calibrate.

    Parameters
    ----------
    client : OneLampClient
        With a key of scope ``survey`` or ``admin``.
    scenario : mapping
        A data set's ``scenario.json``.
    calibration : bool
        Post the scenario's ``calibration`` (when it has one).

    Returns
    -------
    SetupReport
    """
    building: Mapping[str, Any] = scenario["building"]
    building_id = str(building["building_id"])
    actions: list[SetupAction] = []
    building_fields = {k: v for k, v in building.items() if k != "building_id"}
    actions.append(
        _ensure(
            "building",
            building_id,
            building,
            lambda: client.get_building(building_id),
            lambda: client.create_building(
                building_id, str(building["name"]), georeference=building.get("georeference")
            ),
            lambda: client.update_building(building_id, if_match="*", **building_fields),
        )
    )
    levels: Sequence[Mapping[str, Any]] = scenario.get("levels") or []
    for level in levels:
        ordinal = int(level["ordinal"])
        fields = {k: v for k, v in level.items() if k != "ordinal"}
        actions.append(
            _ensure(
                "level",
                str(ordinal),
                level,
                partial(client.get_level, building_id, ordinal),
                partial(
                    client.create_level,
                    building_id,
                    ordinal,
                    str(level["short_name"]),
                    float(level.get("elevation_m", 0.0)),
                ),
                partial(client.update_level, building_id, ordinal, if_match="*", **fields),
            )
        )
    for lamp in scenario.get("lamps") or []:
        lamp_id = str(lamp["lamp_id"])
        actions.append(
            _ensure(
                "lamp",
                lamp_id,
                lamp,
                partial(client.get_lamp, building_id, lamp_id),
                partial(client.create_lamp, building_id, lamp),
                partial(client.replace_lamp, building_id, lamp_id, lamp, if_match="*"),
            )
        )
    camera: Mapping[str, Any] = scenario["camera"]
    camera_id = str(camera["camera_id"])
    actions.append(
        _ensure(
            "camera",
            camera_id,
            camera,
            lambda: client.get_camera(camera_id),
            lambda: client.create_camera(camera),
            lambda: client.replace_camera(camera, if_match="*"),
        )
    )
    result: Calibration | None = None
    reference_set = scenario.get("calibration")
    if calibration and reference_set:
        result = calibrate(client, building_id, camera_id, reference_set)
        actions.append(SetupAction("calibration", str(reference_set["lamp_id"]), "calibrated"))
    return SetupReport(tuple(actions), result)
