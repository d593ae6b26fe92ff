"""Random and extreme locate inputs never produce a 500 (seeded, so failures reproduce)."""

from __future__ import annotations

import numpy as np

from tests.api.bodies import CAMERA, ITF_LAMP, REFERENCES, make_lab
from tests.api.features import observation, orientation


def test_random_locate_inputs_never_500(client) -> None:
    make_lab(client)
    cal = {
        "building_id": "lab",
        "lamp_id": "L-017",
        "camera_id": "vivo-y3",
        "references": REFERENCES,
    }
    assert client.post("/v1/calibrations", json=cal).status_code == 201
    rng = np.random.default_rng(20261213)
    base = observation(ITF_LAMP, (0.5, 0.5, 0.0))
    algorithms = ["auto", "all", "beacon-linear", "ellipse-pinhole", "rss-aoa", "conic-pose"]
    for _ in range(150):
        obs = dict(base)
        scale = 10.0 ** rng.integers(-3, 6)
        obs["center_px"] = (rng.normal(size=2) * scale).tolist()
        major = float(abs(rng.normal()) * scale + 1e-3)
        obs["ellipse"] = {
            "center_px": (rng.normal(size=2) * scale).tolist(),
            "major_px": major,
            "minor_px": major * float(rng.uniform(0.01, 1.0)),
            "angle_deg": float(rng.uniform(-360, 360)),
        }
        obs["beacon_px"] = (
            obs["center_px"] if rng.random() < 0.2 else (rng.normal(size=2) * scale).tolist()
        )
        obs["rss"] = float(10.0 ** rng.uniform(-12, 3))
        euler = tuple(float(v) for v in rng.uniform(-180, 180, size=3))
        body = {
            "building_id": "lab",
            "camera_id": "vivo-y3",
            "observations": [obs],
            "orientation": orientation(euler),
            "algorithm": str(rng.choice(algorithms)),
            "receiver_height_m": float(rng.uniform(-50, 50)) if rng.random() < 0.5 else None,
            "mode": str(rng.choice(["paper", "best"])),
        }
        r = client.post("/v1/locate", json=body)
        assert r.status_code in (200, 422), (r.status_code, r.text, body)
        if r.status_code == 200:
            out = r.json()
            assert all(np.isfinite([out["position"][k] for k in "xyz"]))


def _edge_body(**changes) -> dict:
    obs = observation(ITF_LAMP, (0.5, 0.5, 0.0))
    obs["beacon_px"] = [obs["center_px"][0] + 150.0, obs["center_px"][1]]
    body = {
        "building_id": "lab",
        "camera_id": "vivo-y3",
        "observations": [obs],
        "orientation": orientation((0.0, 0.0, 0.0)),
        "algorithm": "all",
    }
    body.update(changes)
    return body


def test_edge_numbers_of_issue_13_are_no_500(client) -> None:
    # Each of these answered 500 (and logged two tracebacks) before.
    make_lab(client)
    good = _edge_body()
    assert client.post("/v1/locate", json=good).status_code == 200
    obs = good["observations"][0]
    tiny = {**obs, "ellipse": {**obs["ellipse"], "major_px": 1e-100, "minor_px": 1e-100}}
    r = client.post("/v1/locate", json=_edge_body(observations=[tiny]))
    assert r.status_code == 422 and "major_px" in r.text
    thin = {**obs, "ellipse": {**obs["ellipse"], "major_px": 1e5, "minor_px": 0.5}}
    for euler in ((0.0, 0.0, 0.0), (0.0, 90.0, 0.0), (30.0, 90.0, 90.0)):
        body = _edge_body(observations=[thin], orientation=orientation(euler))
        r = client.post("/v1/locate", json=body)
        assert r.status_code in (200, 422), r.text
    # Pitched 90 deg, the outline contradicts the IMU: the failures name the lamp they were on.
    body = _edge_body(observations=[thin], orientation=orientation((0.0, 90.0, 0.0)))
    failed = client.post("/v1/locate", json={**body, "algorithm": "all"}).json()["failed"]
    assert {f["algorithm"] for f in failed} >= {"conic-pose", "ellipse-pinhole"}
    assert {f["lamp_id"] for f in failed} == {"L-017"}
    camera = {k: v for k, v in CAMERA.items() if k != "camera_id"}
    for k in (1000.0, -1000.0):
        cam = {**camera, "distortion": [k, k, 0.0, 0.0, k]}
        r = client.post("/v1/locate", json=_edge_body(camera_id=None, camera=cam))
        assert r.status_code == 422, r.text
        assert "undistorted" in r.json()["detail"]
    cam = {**camera, "distortion": [0.0] * 15}
    assert client.post("/v1/locate", json=_edge_body(camera_id=None, camera=cam)).status_code == 422


def test_pixels_and_metres_are_strict_numbers(client) -> None:
    # ["1", "2"] and [true, false] were taken as pixel coordinates.
    make_lab(client)
    good = _edge_body()
    obs = good["observations"][0]
    for centre in (["1", "2"], [True, False], [1, "2"]):
        r = client.post("/v1/locate", json=_edge_body(observations=[{**obs, "center_px": centre}]))
        assert r.status_code == 422, r.text
    r = client.post("/v1/locate", json=_edge_body(receiver_height_m="1.5"))
    assert r.status_code == 422
    ints = {**obs, "center_px": [int(v) for v in obs["center_px"]]}  # integers are numbers
    assert client.post("/v1/locate", json=_edge_body(observations=[ints])).status_code == 200
    r = client.post(
        "/v1/buildings/lab/lamps",
        json={**ITF_LAMP, "lamp_id": "L-9", "position": {"x": "1", "y": 0, "z": 2}},
    )
    assert r.status_code == 422
