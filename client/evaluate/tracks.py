"""A simulated walk replayed through the tracks API, scored against its truth.

What ``onelamp eval-walk`` runs (docs/tracking.md#evaluation-through-the-api). A walk of
:mod:`client.sim.walk` is cut into epochs of ``epoch_s`` (its IMU samples and the lamp
observations of that time) and posted with :meth:`~client.OneLampClient.post_track_epoch`;
every answer's state is scored at the epoch's last stamp from the first lamp fix on, the
smoothed trajectory of :meth:`~client.OneLampClient.get_track` at the same instants. The two
baselines come from the same data through the same server:

- ``hold_last``: every lamp observation sent alone to ``POST /v1/locate``
  (``ellipse-pinhole``, the single-lamp fix of docs/algorithms.md#cheng-ellipse-pinhole), the last
  fix held until the next;
- ``dead_reckoning``: a second track given the same epochs, but no lamp once it has a state.

Figures (docs/simulator.md's statistics): mean, p90 and max horizontal error, the share of
epochs within 0.5 m, and for the filter and the smoother the share of epochs whose stated
95 % radius holds the truth. Talks HTTP only.
"""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from client._endpoints import Body
from client.errors import AlreadyExistsError, OneLampError
from client.models import TrackDetail
from client.sim.walk import Walk

METHODS = ("filtered", "smoothed", "hold_last", "dead_reckoning")
EPOCH_S = 0.5


@dataclass(frozen=True)
class WalkScores:
    """One replayed walk: at each scored instant ``t`` the truth and every method's
    horizontal position (m), and the stated 95 % radii of the filter and the smoother."""

    t: np.ndarray
    truth: np.ndarray
    positions: dict[str, np.ndarray]
    radii: dict[str, np.ndarray]
    lamps_used: int
    lamps_rejected: int

    def errors(self, method: str) -> np.ndarray:
        return np.asarray(np.hypot(*(self.positions[method] - self.truth).T))


def walk_epochs(walk: Walk, epoch_s: float = EPOCH_S) -> list[dict[str, Any]]:
    """The walk as ``POST /v1/tracks/{id}/epochs`` bodies, in order (empty epochs skipped)."""
    out: list[dict[str, Any]] = []
    for start in np.arange(0.0, walk.t[-1], epoch_s):
        sel = (walk.t >= start) & (walk.t < start + epoch_s)
        if not sel.any():
            continue
        obs = [
            {k: v for k, v in f.items() if k != "misidentified"}
            for f in walk.frames
            if start <= f["t"] < start + epoch_s
        ]
        imu = {"t": walk.t[sel].tolist(), "accel": walk.accel[sel].tolist()}
        imu["gyro"] = walk.gyro[sel].tolist()
        bsel = (walk.baro_t >= start) & (walk.baro_t < start + epoch_s)
        baro = [
            {"t": float(t), "pressure_pa": float(p)}
            for t, p in zip(walk.baro_t[bsel], walk.baro_pa[bsel], strict=True)
        ]
        out.append({"sequence": len(out) + 1, "observations": obs, "imu": imu, "barometer": baro})
    return out


def setup_walk(client: Any, walk: Walk, building_id: str) -> None:
    """The walk's building, level, surveyed lamps and camera profile (kept if present)."""
    for create in (
        lambda: client.create_building(building_id, building_id),
        lambda: client.create_level(building_id, walk.level, f"L{walk.level}"),
        lambda: client.create_camera(walk.camera.to_body()),
        *(
            (lambda lamp=lamp: client.create_lamp(building_id, lamp.to_body()))
            for lamp in walk.lamps
        ),
    ):
        with contextlib.suppress(AlreadyExistsError):
            create()


def _single_fix(client: Any, building_id: str, camera_id: str, obs: Body) -> np.ndarray | None:
    """The lamp observation alone through ``/v1/locate``; None when the server gives no fix."""
    body = {
        "building_id": building_id,
        "camera_id": camera_id,
        "orientation": obs["orientation"],
        "algorithm": "ellipse-pinhole",
        "observations": [{k: v for k, v in obs.items() if k not in ("t", "orientation")}],
    }
    if "sigmas" in obs:
        body["sigmas"] = body["observations"][0].pop("sigmas")
    try:
        fix = client.locate(body)
    except OneLampError:
        return None
    return np.array([fix.position.x, fix.position.y])


def _smoothed_at(detail: TrackDetail, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The smoothed trajectory at the scored instants (each an epoch's last node)."""
    times = np.array([p.t for p in detail.smoothed])
    # An epoch's last node is the first at its time: the next epoch may open at that time.
    k = np.minimum(np.searchsorted(times, t, side="left"), times.size - 1)
    k = np.where(times[k] > t, np.maximum(k - 1, 0), k)
    xy = np.array([[p.position.x, p.position.y] for p in detail.smoothed])
    radius = np.array([p.horizontal_m for p in detail.smoothed])
    return xy[k], radius[k]


def replay_walk(client: Any, walk: Walk, building_id: str, epoch_s: float = EPOCH_S) -> WalkScores:
    """Post ``walk`` through the tracks API and score it (the tracks are deleted after)."""
    camera_id = walk.camera.camera_id
    track = client.create_track(building_id, camera_id).track_id
    dr = client.create_track(building_id, camera_id).track_id
    rows: dict[str, list[Any]] = {k: [] for k in ("t", "filtered", "r95", "hold", "dr")}
    last_fix: np.ndarray | None = None
    dr_started = False
    used = rejected = 0
    try:
        for epoch in walk_epochs(walk, epoch_s):
            res = client.post_track_epoch(track, epoch)
            dr_res = client.post_track_epoch(
                dr, epoch if not dr_started else {**epoch, "observations": []}
            )
            dr_started = dr_res.state is not None
            lamps = [m for m in res.measurements if m.kind == "lamp"]
            used += sum(m.used for m in lamps)
            rejected += sum(not m.used for m in lamps)
            for obs in epoch["observations"]:
                fix = _single_fix(client, building_id, camera_id, obs)
                last_fix = fix if fix is not None else last_fix
            if res.state is None or dr_res.state is None or last_fix is None:
                continue
            rows["t"].append(res.state.t)
            rows["filtered"].append([res.state.position.x, res.state.position.y])
            rows["r95"].append(res.state.accuracy.horizontal_m)
            rows["hold"].append(last_fix)
            rows["dr"].append([dr_res.state.position.x, dr_res.state.position.y])
        detail = client.get_track(track)
    finally:
        for tid in (track, dr):
            client.delete_track(tid)
    t = np.asarray(rows["t"], dtype=float)
    smoothed, smoothed_r95 = _smoothed_at(detail, t)
    return WalkScores(
        t=t,
        truth=walk.truth_at(t)[:, :2],
        positions={
            "filtered": np.asarray(rows["filtered"], dtype=float),
            "smoothed": smoothed,
            "hold_last": np.asarray(rows["hold"], dtype=float),
            "dead_reckoning": np.asarray(rows["dr"], dtype=float),
        },
        radii={"filtered": np.asarray(rows["r95"], dtype=float), "smoothed": smoothed_r95},
        lamps_used=used,
        lamps_rejected=rejected,
    )


def summarize_walks(runs: Sequence[WalkScores]) -> dict[str, dict[str, float]]:
    """Per method, pooled over ``runs``: mean, p90, max, within 0.5 m, and (filter and
    smoother) the coverage of the stated 95 % radius."""
    out: dict[str, dict[str, float]] = {}
    for method in METHODS:
        err = np.concatenate([r.errors(method) for r in runs])
        row = {
            "mean": float(err.mean()),
            "p90": float(np.percentile(err, 90)),
            "max": float(err.max()),
            "within_0.5m": float((err <= 0.5).mean()),
        }
        if method in runs[0].radii:
            radius = np.concatenate([r.radii[method] for r in runs])
            row["coverage_95"] = float((err <= radius).mean())
        out[method] = row
    return out
