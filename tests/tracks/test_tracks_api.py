"""/v1/tracks through the app on SQLite and PostgreSQL: a simulated walk posted as epochs gives
the library's own answer, sequences order concurrent posts, bad input is a problem response."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from server.positioning.tracking import ImuBatch, TrackFilter
from server.positioning.tracking.barometer import scale_height
from tests.api.bodies import assert_problem
from tests.tracking.walk_driver import camera_of, measurement, simulate

WALK_S = 30.0


@pytest.fixture(scope="module")
def walk():
    return simulate(7, duration_s=WALK_S)


def _setup(client, walk) -> None:
    assert client.post("/v1/buildings", json={"building_id": "hq", "name": "HQ"}).status_code == 201
    level = {"ordinal": 0, "short_name": "G", "elevation_m": 0.0}
    assert client.post("/v1/buildings/hq/levels", json=level).status_code == 201
    for lamp in walk.lamps:
        r = client.post("/v1/buildings/hq/lamps", json=lamp.to_body())
        assert r.status_code == 201, r.text
    r = client.post("/v1/cameras", json=walk.camera.to_body())
    assert r.status_code == 201, r.text


def _open(client, walk) -> str:
    body = {"building_id": "hq", "camera_id": walk.camera.camera_id, "device_id": "phone-1"}
    r = client.post("/v1/tracks", json=body)
    assert r.status_code == 201, r.text
    return str(r.json()["track_id"])


def _epochs(walk) -> list[dict[str, Any]]:
    out = []
    for k, start in enumerate(np.arange(0.0, walk.t[-1], 0.5)):
        sel = (walk.t >= start) & (walk.t < start + 0.5)
        obs = [
            {key: v for key, v in f.items() if key != "misidentified"}
            for f in walk.frames
            if start <= f["t"] < start + 0.5
        ]
        out.append(
            {
                "sequence": k + 1,
                "observations": obs,
                "imu": {
                    "t": walk.t[sel].tolist(),
                    "accel": walk.accel[sel].tolist(),
                    "gyro": walk.gyro[sel].tolist(),
                },
            }
        )
    return out


def test_a_walk_through_the_api_is_the_librarys_walk(client, walk) -> None:
    _setup(client, walk)
    track = _open(client, walk)
    lib = TrackFilter()
    cam = camera_of(walk)
    last = None
    for body in _epochs(walk):
        r = client.post(f"/v1/tracks/{track}/epochs", json=body)
        assert r.status_code == 200, r.text
        last = r.json()
        imu = body["imu"]
        lib.process(
            ImuBatch(np.asarray(imu["t"]), np.asarray(imu["accel"]), np.asarray(imu["gyro"])),
            lamps=[
                measurement({**o, "misidentified": False}, walk, cam) for o in body["observations"]
            ],
        )
    assert last is not None and last["state"] is not None
    est = lib.estimate()
    assert est is not None
    p = last["state"]["position"]
    # The stored lamps are the surveyed ones the library used: the same answer, to JSON's
    # round trip of the state.
    np.testing.assert_allclose([p["x"], p["y"], p["z"]], est.position, atol=1e-6)
    truth = walk.truth_at(last["state"]["t"])[0]
    assert np.hypot(p["x"] - truth[0], p["y"] - truth[1]) < 1.0
    assert last["state"]["level"] == {"ordinal": 0, "short_name": "G"}
    assert last["state"]["accuracy"]["confidence"] == 0.95
    kinds = {m["kind"] for m in last["measurements"]}
    assert kinds <= {"lamp", "heading", "step", "barometer"}

    r = client.get(f"/v1/tracks/{track}")
    assert r.status_code == 200, r.text
    detail = r.json()
    assert detail["sequence"] == len(_epochs(walk))
    assert len(detail["filtered"]) == len(detail["smoothed"]) > 10
    t = np.array([pt["t"] for pt in detail["smoothed"]])
    xy = np.array([[pt["position"]["x"], pt["position"]["y"]] for pt in detail["smoothed"]])
    fxy = np.array([[pt["position"]["x"], pt["position"]["y"]] for pt in detail["filtered"]])
    true = walk.truth_at(t)[:, :2]
    assert np.hypot(*(xy - true).T).mean() <= np.hypot(*(fxy - true).T).mean()

    assert client.delete(f"/v1/tracks/{track}").status_code == 204
    assert_problem(client.get(f"/v1/tracks/{track}"), 404, "not-found")
    assert_problem(client.delete(f"/v1/tracks/{track}"), 404, "not-found")


def test_sequence_numbers_order_epochs(client, walk) -> None:
    _setup(client, walk)
    track = _open(client, walk)
    first, second = _epochs(walk)[:2]
    assert client.post(f"/v1/tracks/{track}/epochs", json=first).status_code == 200
    # The same sequence again (a retry, or another replica's copy) is stale.
    assert_problem(client.post(f"/v1/tracks/{track}/epochs", json=first), 409, "stale-sequence")
    # So is one that skips ahead.
    skip = {**second, "sequence": 3}
    assert_problem(client.post(f"/v1/tracks/{track}/epochs", json=skip), 409, "stale-sequence")
    assert client.post(f"/v1/tracks/{track}/epochs", json=second).status_code == 200
    # Time going back before the track's last stamp.
    back = {**first, "sequence": 3}
    assert_problem(client.post(f"/v1/tracks/{track}/epochs", json=back), 422, "epoch-out-of-order")


def test_misidentified_and_unknown_lamps_are_reported_not_used(client, walk) -> None:
    _setup(client, walk)
    track = _open(client, walk)
    epochs = _epochs(walk)
    seen = next(i for i, e in enumerate(epochs) if e["observations"])
    for e in epochs[: seen + 4]:
        assert client.post(f"/v1/tracks/{track}/epochs", json=e).status_code == 200
    body = {**epochs[seen + 4]}
    obs = walk.frames[0]
    t0 = body["imu"]["t"][0]
    far = next(lp for lp in walk.lamps if abs(lp.position[0] - walk.truth_at(t0)[0][0]) > 6)
    body["observations"] = [
        {**{k: v for k, v in obs.items() if k != "misidentified"}, "t": t0, "lamp_id": far.lamp_id},
        {**{k: v for k, v in obs.items() if k != "misidentified"}, "t": t0, "lamp_id": "NOPE"},
    ]
    body["barometer"] = [{"t": t0, "pressure_pa": 101_325.0}]
    r = client.post(f"/v1/tracks/{track}/epochs", json=body)
    assert r.status_code == 200, r.text
    lamps = [m for m in r.json()["measurements"] if m["kind"] == "lamp"]
    reasons = {m["lamp_id"]: m["reason"] for m in lamps}
    assert reasons == {far.lamp_id: "mahalanobis-gate", "NOPE": "unknown-lamp"}
    assert not any(m["used"] for m in lamps)
    baro = [m for m in r.json()["measurements"] if m["kind"] == "barometer"]
    # The track's first reading sets the barometric reference (docs/tracking.md#barometer).
    assert baro == [
        {"kind": "barometer", "t": t0, "used": True, "lamp_id": None,
         "reason": "barometer-reference-set", "mahalanobis_d2": None, "gate_d2": None}
    ]  # fmt: skip


def test_the_barometer_moves_the_track_to_the_level_it_climbed_to(client, walk) -> None:
    _setup(client, walk)
    upper = {"ordinal": 1, "short_name": "1", "elevation_m": 3.5}
    assert client.post("/v1/buildings/hq/levels", json=upper).status_code == 201
    track = _open(client, walk)
    epochs = _epochs(walk)
    seen = next(i for i, e in enumerate(epochs) if e["observations"])
    pa = dict(zip(walk.baro_t.round(3).tolist(), walk.baro_pa.tolist(), strict=True))

    def post(body: dict[str, Any], lift_m: float) -> dict[str, Any]:
        t = body["imu"]["t"]
        baro = [
            {"t": tb, "pressure_pa": p * math.exp(-lift_m / scale_height())}
            for tb, p in pa.items()
            if t[0] <= tb <= t[-1]
        ]
        r = client.post(f"/v1/tracks/{track}/epochs", json={**body, "barometer": baro})
        assert r.status_code == 200, r.text
        return dict(r.json())

    for e in epochs[: seen + 6]:
        out = post(e, 0.0)
    assert out["state"]["level"]["ordinal"] == 0
    # Then a lift: the pressure falls by 3.5 m's worth, no lamp is seen.
    reasons = []
    for e in epochs[seen + 6 : seen + 14]:
        out = post({**e, "observations": []}, 3.5)
        reasons += [m["reason"] for m in out["measurements"] if m["kind"] == "barometer"]
    assert "height-reset-to-barometer" in reasons, reasons
    assert out["state"]["level"] == {"ordinal": 1, "short_name": "1"}
    assert out["state"]["position"]["z"] == pytest.approx(walk.position[0, 2] + 3.5, abs=0.3)


@pytest.mark.parametrize(
    "change",
    [
        {"imu": {"t": [0.0, 0.0], "accel": [[0, 0, 9.8]] * 2, "gyro": [[0, 0, 0]] * 2}},
        {"imu": {"t": [0.0], "accel": [[0, 0, 9.8]] * 2, "gyro": [[0, 0, 0]]}},
        {"sequence": 0},
        {"steps": [{"t": 0.1, "length_m": -1}]},
        {"observations": [{"t": 0.0, "lamp_id": "C-01", "center_px": [1, 2]}]},
        {"unknown": 1},
    ],
)
def test_bad_epochs_are_422_problems(client, walk, change) -> None:
    _setup(client, walk)
    track = _open(client, walk)
    body = {"sequence": 1, **change}
    assert_problem(client.post(f"/v1/tracks/{track}/epochs", json=body), 422)


def test_tracks_need_a_building_a_camera_and_a_locate_key(client, walk) -> None:
    _setup(client, walk)
    bad = {"building_id": "nope", "camera_id": walk.camera.camera_id}
    assert_problem(client.post("/v1/tracks", json=bad), 404)
    bad = {"building_id": "hq", "camera_id": "nope"}
    assert_problem(client.post("/v1/tracks", json=bad), 404)
    assert_problem(client.get("/v1/tracks/" + "0" * 32), 404)
    assert_problem(client.get("/v1/tracks/not-an-id"), 422)
    r = client.post("/v1/keys", json={"name": "survey", "scopes": ["survey"]})
    secret = r.json()["secret"]
    body = {"building_id": "hq", "camera_id": walk.camera.camera_id}
    assert_problem(client.post("/v1/tracks", json=body, headers={"X-API-Key": secret}), 403)


EDGES = [
    {"imu": {"t": [1.0], "accel": [[0.0, 0.0, 0.0]], "gyro": [[0.0, 0.0, 0.0]]}},
    {"imu": {"t": [1.0, 1.005], "accel": [[1e4, -1e4, 1e4]] * 2, "gyro": [[1e4, 1e4, -1e4]] * 2}},
    {"steps": [{"t": 1e9, "heading_deg": 359.9, "length_m": 3.0}]},
    {"steps": [{"t": -1e9}, {"t": -1e9}]},
]


@pytest.mark.parametrize("change", EDGES)
def test_edge_values_inside_the_schema_are_never_a_5xx(client, walk, change) -> None:
    _setup(client, walk)
    track = _open(client, walk)
    first = _epochs(walk)
    seq = 1
    for body in first[: next(i for i, e in enumerate(first) if e["observations"]) + 1]:
        assert client.post(f"/v1/tracks/{track}/epochs", json=body).status_code == 200
        seq += 1
    t_last = first[seq - 2]["imu"]["t"][-1]
    # Tiny outline at the image corner, gimbal-lock orientation, then the edge batch.
    obs = {
        "t": t_last + 0.01, "lamp_id": walk.lamps[0].lamp_id, "center_px": [0.0, 0.0],
        "ellipse": {"center_px": [0.0, 0.0], "major_px": 0.5, "minor_px": 0.5},
        "orientation": {"euler_deg": {"yaw": 0.0, "pitch": 90.0, "roll": 0.0}},
    }  # fmt: skip
    r = client.post(f"/v1/tracks/{track}/epochs", json={"sequence": seq, "observations": [obs]})
    assert r.status_code < 500, r.text
    shifted = dict(change)
    if "imu" in change:
        imu = change["imu"]
        shifted["imu"] = {**imu, "t": [t_last + 1.0 + t for t in imu["t"]]}
    r = client.post(f"/v1/tracks/{track}/epochs", json={"sequence": seq + 1, **shifted})
    assert r.status_code < 500, r.text
    assert client.get(f"/v1/tracks/{track}").status_code == 200
