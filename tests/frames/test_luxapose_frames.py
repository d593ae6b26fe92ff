"""The real Luxapose frames through POST /v1/locate/frame: every rig lamp identified, and the
pose solved from all of them is a camera below the lamps, looking up (data in ../shared)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from server.positioning.rotations import R_from_quaternion
from tests.api.bodies import assert_problem
from tests.realdata import data_set, skip_unless

DATA = data_set("luxapose")
FRAMES = {
    "small_blob.jpg": {"f2000", "f2500", "f3000", "f3500", "f4000"},
    "2014-02-27--18-15-03-62.jpg": {"f3000", "f3500", "f4000"},
    # f2000's image spans only about two stripe periods (an FFT reads it 8 % high).
    "2014-02-27--18-16-34-97.jpg": {"f2000", "f3000", "f3500", "f4000"},
}
pytestmark = skip_unless("luxapose")


def _rig(client) -> None:
    rig = json.loads((DATA / "rig.json").read_text())
    camera = json.loads((DATA / "camera.json").read_text())
    assert (
        client.post(
            "/v1/buildings", json={"building_id": rig["building_id"], "name": "Luxapose rig"}
        ).status_code
        == 201
    )
    assert (
        client.post(
            f"/v1/buildings/{rig['building_id']}/levels", json={"ordinal": 0, "short_name": "G"}
        ).status_code
        == 201
    )
    for lamp in rig["lamps"]:
        r = client.post(f"/v1/buildings/{rig['building_id']}/lamps", json={**lamp, "level": 0})
        assert r.status_code == 201, r.text
    assert client.post("/v1/cameras", json=camera).status_code == 201


@pytest.mark.parametrize("name", sorted(FRAMES))
def test_real_frame_multi_lamp_pose(client, name: str) -> None:
    _rig(client)
    meta = {"building_id": "luxapose-rig", "camera_id": "lumia-1020-rear", "algorithm": "all"}
    data = (DATA / name).read_bytes()
    r = client.post(
        "/v1/locate/frame",
        files={"image": (name, data, "image/jpeg")},
        data={"meta": json.dumps(meta)},
    )
    assert r.status_code == 200, r.text
    out = r.json()
    assert {lamp["lamp_id"] for lamp in out["lamps"]} == FRAMES[name], out["unidentified"]
    assert out["algorithm"] == "multi-lamp"
    assert out["unidentified"] == [], out["unidentified"]  # nothing spurious, nothing left out
    assert out["position"]["z"] < 2.46 - 0.5, out["position"]
    R = R_from_quaternion(np.asarray(out["orientation"]["quaternion"]))
    assert R[2, 2] > 0.5, "the camera's optical axis must point up at the ceiling"
    assert ("frame-turned-90" in out["quality_flags"]) == name.startswith("2014")
    assert out["timing_ms"]["decode"] > 0 and out["timing_ms"]["vision"] > 0
    # The echoed features give the same fix through /v1/locate, and agree with themselves
    # (lamp ids and decoded signals, duties biased as real frames bias them).
    again = client.post("/v1/locate", json=out["features"])
    assert again.status_code == 200, again.text
    same = again.json()
    assert not [f for f in same["quality_flags"] if f.startswith("signal-mismatch")]
    assert all(abs(same["position"][k] - out["position"][k]) < 1e-9 for k in "xyz")


def test_a_frame_of_the_rig_with_an_unknown_building_lamp_set(client) -> None:
    _rig(client)
    # Remove two of the three lamps the turned frame shows: it still identifies the third,
    # but one lamp cannot fix a pose without diameter, beacon or IMU.
    for lamp_id in ("f3000", "f3500"):
        tag = client.get(f"/v1/buildings/luxapose-rig/lamps/{lamp_id}").headers["ETag"]
        assert (
            client.delete(
                f"/v1/buildings/luxapose-rig/lamps/{lamp_id}", headers={"If-Match": tag}
            ).status_code
            == 204
        )
    name = "2014-02-27--18-15-03-62.jpg"
    meta = {"building_id": "luxapose-rig", "camera_id": "lumia-1020-rear"}
    r = client.post(
        "/v1/locate/frame",
        files={"image": (name, (DATA / name).read_bytes(), "image/jpeg")},
        data={"meta": json.dumps(meta)},
    )
    assert_problem(r, 422, "insufficient-inputs")
