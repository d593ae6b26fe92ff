"""Per-process cache of each building's lamp table, keyed by its ``lamp_db_version``.

The lamp table is small and read-mostly. A locate request asks the database only for the
building's current version (one indexed row); when it matches the cached snapshot, no lamp
rows are read. Every admin write bumps the version, so a stale snapshot is never used. Not
even that read is made while the locate inputs' change count, read with the request's key,
is the one this worker made it at (:meth:`LampCache.remembered_inputs`).
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from server.positioning.types import CameraIntrinsics, ChenCalibration, Lamp


@dataclass(frozen=True)
class CachedLamp:
    """What the locate path needs of a lamp, converted once per version."""

    pk: int
    lamp_id: str
    level_ordinal: int
    level_short_name: str
    scheme: str
    pwm_frequency_hz: float | None
    pwm_duty: float | None
    itf_code: str | None
    model: Lamp
    # The registered signal as the API shows it; the frame pipeline decodes against these.
    modulation: Mapping[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class BuildingSnapshot:
    building_pk: int
    building_id: str
    lamp_db_version: str
    lamps: Mapping[str, CachedLamp]
    # (lamp_id, camera_id) -> newest Chen calibration
    calibrations: Mapping[tuple[str, str], ChenCalibration] = field(default_factory=dict)
    levels: Mapping[int, str] = field(default_factory=dict)


class StoredCamera(NamedTuple):
    """A stored camera profile as the locate paths read it: the intrinsics, and the rolling
    shutter's fields that the frame path reads its stripes with."""

    intrinsics: CameraIntrinsics
    camera_id: str
    rolling_axis: str
    row_time_s: float | None
    exposure_s: float | None


# What the locate path reads of a building besides its lamps: its pk, its lamp_db_version and
# the columns of the requested camera profile (None: no such camera or none asked for).
BuildingRead = tuple[int, str, Mapping[str, Any] | None]


class LampCache:
    """A small thread-safe LRU of building snapshots.

    Each snapshot remembers when the database last confirmed its version (a hit or a put);
    :meth:`recent` serves it through a database outage while that is younger than
    ``max_stale_s`` (``server.services.resilience``).
    """

    def __init__(self, max_buildings: int = 256, max_stale_s: float = 0.0) -> None:
        self._max = max_buildings
        self.max_stale_s = max_stale_s
        self._lock = threading.Lock()
        self._items: OrderedDict[str, BuildingSnapshot] = OrderedDict()
        self._confirmed: dict[str, float] = {}
        # (building_id, camera_id) -> what the database answered, valid while the locate
        # inputs' change count is still _inputs_epoch (see remembered_inputs).
        self._inputs: dict[tuple[str, str | None], BuildingRead] = {}
        self._inputs_epoch: int | None = None
        self.hits = 0
        self.misses = 0

    def get(self, building_id: str, version: str) -> BuildingSnapshot | None:
        with self._lock:
            snap = self._items.get(building_id)
            if snap is None or snap.lamp_db_version != version:
                self.misses += 1
                return None
            self._items.move_to_end(building_id)
            self._confirmed[building_id] = time.monotonic()
            self.hits += 1
            return snap

    def recent(self, building_id: str, max_age_s: float | None = None) -> BuildingSnapshot | None:
        """The snapshot if its version was confirmed less than ``max_age_s`` ago."""
        age = self.max_stale_s if max_age_s is None else max_age_s
        with self._lock:
            snap = self._items.get(building_id)
            confirmed = self._confirmed.get(building_id)
        if snap is None or confirmed is None or time.monotonic() - confirmed > age:
            return None
        return snap

    def peek(self, building_id: str) -> BuildingSnapshot | None:
        with self._lock:
            return self._items.get(building_id)

    def put(self, snap: BuildingSnapshot) -> None:
        with self._lock:
            self._items[snap.building_id] = snap
            self._items.move_to_end(snap.building_id)
            self._confirmed[snap.building_id] = time.monotonic()
            while len(self._items) > self._max:
                old, _ = self._items.popitem(last=False)
                self._confirmed.pop(old, None)

    def remembered_inputs(
        self, epoch: int, building_id: str, camera_id: str | None
    ) -> BuildingRead | None:
        """The building's version and camera read remembered for ``(building_id,
        camera_id)``, if it was read while the locate inputs' change count was already
        ``epoch``; None otherwise. Every change to a building, its lamps or a camera profile
        raises the count (server.db.repositories.ChangeCounter), so an answer remembered at
        the current count is the answer the database would give now."""
        with self._lock:
            if epoch != self._inputs_epoch:
                return None
            return self._inputs.get((building_id, camera_id))

    def remember_inputs(
        self, epoch: int, building_id: str, camera_id: str | None, found: BuildingRead
    ) -> None:
        """Remember a read made at change count ``epoch`` (read *before* it, with the key)."""
        with self._lock:
            if epoch != self._inputs_epoch:
                self._inputs.clear()
                self._inputs_epoch = epoch
            if len(self._inputs) >= 4 * self._max:
                self._inputs.clear()
            self._inputs[(building_id, camera_id)] = found

    def clear(self) -> None:
        with self._lock:
            self._items.clear()
            self._confirmed.clear()
            self._inputs.clear()
            self._inputs_epoch = None
