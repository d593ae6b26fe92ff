"""The console end to end in Debian's Chromium against a real uvicorn: its static files and
headers, sign-in, surveying a building (add, move, delete, import, export, survey:check
colours), a concurrent edit, the frame inspector on a rendered frame, and the first paint of a
500-lamp level. Every tab is watched for console errors and requests to other hosts
(``conftest.Tab``); screenshots go to ``runs/console-screenshots/``."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import httpx
import pytest

from client.sim.dataset import simulate
from tests.conftest import ADMIN_KEY
from tests.console.conftest import PHONE, Tab
from tests.reliability.live import Live

pytestmark = pytest.mark.e2e

LEVEL_COLORS = {"ok": (30, 125, 50), "warning": (179, 92, 0), "error": (198, 40, 40)}
FIX_DOT = (255, 31, 143)
IDENTIFIED = (0, 230, 118)


def _admin(live: Live) -> httpx.Client:
    return httpx.Client(base_url=live.url, headers={"X-API-Key": ADMIN_KEY}, timeout=30)


def _view(tab: Tab, canvas: str) -> tuple[float, float, float]:
    """The plan's world -> screen transform (CSS pixels), as the console last drew it."""
    d = tab.page.eval_on_selector(canvas, "c => ({...c.dataset})")
    return float(d["scale"]), float(d["ox"]), float(d["oy"])


def _on_screen(tab: Tab, canvas: str, x: float, y: float) -> tuple[float, float]:
    scale, ox, oy = _view(tab, canvas)
    return ox + x * scale, oy - y * scale


_CENTROID_JS = """([sel, rgb, tol]) => {
  const c = document.querySelector(sel);
  const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
  let n = 0, su = 0, sv = 0;
  for (let i = 0; i < d.length; i += 4) {
    if (Math.abs(d[i] - rgb[0]) <= tol && Math.abs(d[i + 1] - rgb[1]) <= tol
        && Math.abs(d[i + 2] - rgb[2]) <= tol) {
      const p = i / 4; n++; su += p % c.width; sv += Math.floor(p / c.width);
    }
  }
  const r = c.getBoundingClientRect();
  return {n, u: su / n, v: sv / n, kx: c.width / r.width, ky: c.height / r.height};
}"""


def _centroid(tab: Tab, canvas: str, rgb: tuple[int, int, int], tol: int = 24) -> dict:
    """Where on a canvas (its own pixels) the pixels of one colour are, and how many."""
    return tab.page.evaluate(_CENTROID_JS, [canvas, list(rgb), tol])


def _pixel(tab: Tab, canvas: str, sx: float, sy: float) -> tuple[int, int, int]:
    js = """([sel, x, y]) => {
      const c = document.querySelector(sel);
      const k = c.width / c.getBoundingClientRect().width;
      return Array.from(c.getContext('2d').getImageData(Math.round(x * k), Math.round(y * k), 1, 1).data.slice(0, 3));
    }"""
    r, g, b = tab.page.evaluate(js, [canvas, sx, sy])
    return r, g, b


# --------------------------------------------------------------------------- static files


def test_console_files_carry_a_strict_policy_and_nothing_else_is_served(live: Live) -> None:
    with httpx.Client(base_url=live.url, timeout=10) as c:
        r = c.get("/console")
        assert r.status_code == 308 and r.headers["location"] == "/console/"
        page = c.get("/console/")
        assert page.status_code == 200
        assert page.headers["content-type"].startswith("text/html")
        csp = page.headers["content-security-policy"]
        assert "default-src 'self'" in csp and "script-src 'self'" in csp
        assert "'unsafe-inline'" not in csp and "frame-ancestors 'none'" in csp
        assert page.headers["x-frame-options"] == "DENY"
        assert page.headers["x-content-type-options"] == "nosniff"
        # No inline script or style in the page, nothing from another origin.
        assert "<script>" not in page.text and "style=" not in page.text
        assert "http://" not in page.text and "https://" not in page.text
        js = c.get("/console/js/app.js")
        assert js.headers["content-type"].startswith("text/javascript")
        again = c.get("/console/js/app.js", headers={"If-None-Match": js.headers["etag"]})
        assert again.status_code == 304
        for bad in ("/console/nope.js", "/console/../server/app.py", "/console/js/../../app.py"):
            r = c.get(bad)
            assert r.status_code == 404, bad
            assert r.headers["content-type"].startswith("application/problem+json")
        # The files are no API: the schema leaves them out.
        assert not [p for p in c.get("/openapi.json").json()["paths"] if "console" in p]


def test_the_page_itself_cannot_reach_another_host(tabs: Any) -> None:
    # The browser enforces the policy: a script's call to another origin never leaves.
    tab = tabs()
    tab.open()
    outcome = tab.page.evaluate(
        """async () => {
          try { await fetch('http://192.0.2.1/x'); return 'sent'; }
          catch (e) { return 'refused'; }
        }"""
    )
    assert outcome == "refused"
    assert any("Content Security Policy" in e for e in tab.errors), tab.errors
    assert not tab.foreign
    tab.errors.clear()
    tab.assert_clean()


# --------------------------------------------------------------------------- sign-in


def test_sign_in_refuses_an_unknown_key_and_keeps_the_key_out_of_urls(
    tabs: Any, live: Live
) -> None:
    tab = tabs()
    tab.open()
    msg = tab.page.locator("#signin-message")
    tab.page.fill("#signin-key", "olk.key_000000000000.not-a-real-secret-at-all")
    tab.page.click("#signin-form button[type=submit]")
    msg.get_by_text("does not know this key").wait_for()

    tab.sign_in(ADMIN_KEY)
    tab.page.get_by_role("link", name="Level G (0)").wait_for()
    assert tab.page.evaluate("sessionStorage.getItem('onelamp.apiKey')") == ADMIN_KEY
    assert not [u for u in tab.urls if ADMIN_KEY in u or live.locate_key in u]
    tab.shot("signin-after-desktop")
    tab.assert_clean(allowed_statuses=(401,))


def test_a_locate_key_gets_the_frame_inspector_only(
    tabs: Any, live: Live, chen: tuple[Path, dict]
) -> None:
    root, line = chen
    tab = tabs()
    p = tab.page
    tab.open()
    p.fill("#signin-key", live.locate_key)
    p.click("#signin-form button[type=submit]")
    # Every survey view is out of reach: the console opens the inspector instead.
    p.wait_for_selector("#view-frame:not([hidden])")
    assert "(frame inspector only)" in p.inner_text("#who")
    assert not p.is_visible("#nav a[href='#/buildings']")
    p.locator("#frame-message").get_by_text("locate scope only").wait_for()
    tab.open("#/buildings")
    p.wait_for_function("() => location.hash === '#/frame'")
    assert p.is_visible("#view-frame") and not p.is_visible("#view-buildings")
    # The ids are typed (a locate key may list neither buildings nor cameras).
    assert not p.is_visible("#ff-building") and p.is_visible("#ff-building-id")
    p.locator("#view-frame").get_by_label("Building id").fill(line["meta"]["building_id"])
    p.locator("#view-frame").get_by_label("Camera id").fill(line["meta"]["camera_id"])
    for k, v in line["meta"]["orientation"]["euler_deg"].items():
        p.fill(f"#ff-{k}", str(v))
    p.fill("#ff-height", str(line["meta"]["receiver_height_m"]))
    p.set_input_files("#ff-image", str(root / line["file"]))
    with p.expect_response("**/v1/locate/frame") as answer:
        p.click("#frame-form button[type=submit]")
    body = answer.value.json()
    assert answer.value.status == 200, body
    p.locator("#frame-message").get_by_text("Located with").wait_for()
    assert "lamp L-017, identified" in p.locator("#detections li").nth(0).inner_text()
    p.wait_for_function("() => document.querySelector('#frame-plan').dataset.fixes !== '0'")
    assert p.eval_on_selector("#frame-plan", "c => c.dataset.lamps") == "0"
    assert f"x {body['position']['x']:.3f} m" in p.inner_text("#fix-caption")
    # No survey route was asked: the only 403 is none at all.
    assert not [u for u in tab.urls if "/v1/buildings" in u or "/v1/cameras" in u], tab.urls
    assert not [u for u in tab.urls if live.locate_key in u]
    assert not _serious_violations(tab)
    tab.shot("frame-locate-key-desktop")
    tab.assert_clean()


def test_a_survey_key_surveys_but_is_told_the_inspector_needs_locate(tabs: Any, live: Live) -> None:
    with _admin(live) as admin:
        r = admin.post("/v1/keys", json={"name": "installer", "scopes": ["survey"]})
        assert r.status_code == 201, r.text
        secret = r.json()["secret"]
    tab = tabs()
    tab.sign_in(secret)
    assert "scopes: survey" in tab.page.inner_text("#who")
    tab.page.get_by_role("link", name="Level G (0)").first.click()
    tab.page.get_by_role("button", name="L-017", exact=True).wait_for()
    tab.open("#/frame")
    tab.page.locator("#frame-message").get_by_text("survey scope only").wait_for()
    # /v1/ping refuses a key without locate: that 403 is how the console learns its scopes.
    tab.assert_clean(allowed_statuses=(403,))


# --------------------------------------------------------------------------- surveying


def _add_lamp(tab: Tab, lamp_id: str, x: float, y: float, freq: float) -> None:
    p = tab.page
    p.click("#lamp-add")
    p.fill("#lf-id", lamp_id)
    p.fill("#lf-x", str(x))
    p.fill("#lf-y", str(y))
    p.fill("#lf-z", "2.8")
    p.select_option("#lf-scheme", "pwm")
    p.fill("#lf-f", str(freq))
    p.fill("#lf-duty", "0.5")
    p.click("#lamp-save")
    p.locator("#lamp-message").get_by_text(f"Lamp {lamp_id} saved.").wait_for()


# The buildings view has its list (each building's levels read), not "Loading…".
_LISTED = "() => !document.querySelector('#building-list').textContent.includes('Loading')"


def test_survey_a_building_in_the_console(tabs: Any, live: Live, tmp_path: Path) -> None:
    tab = tabs()
    p = tab.page
    tab.sign_in(ADMIN_KEY)
    p.wait_for_function(_LISTED)
    tab.shot("buildings-desktop")
    p.get_by_text("New building").click()
    p.fill("#nb-id", "site")
    p.fill("#nb-name", "Site")
    p.click("#building-form button[type=submit]")
    p.wait_for_selector("#view-level:not([hidden])")

    # Two lamps sending the same PWM signal: survey:check must flag them, on the plan too.
    _add_lamp(tab, "A-1", 1.0, 1.0, 2000)
    _add_lamp(tab, "A-2", 3.0, 1.0, 2000)
    p.click("#check-run")
    p.locator("#lamp-table").get_by_text("(error)").first.wait_for()
    with _admin(live) as admin:
        check = admin.get("/v1/buildings/site/survey:check").json()
    flagged = {i for issue in check["issues"] for i in issue["lamp_ids"]}
    assert {"A-1", "A-2"} <= flagged
    p.click("[data-zoom=fit]")
    p.wait_for_timeout(100)
    sx, sy = _on_screen(tab, "#level-plan", 1.0, 1.0)
    assert _pixel(tab, "#level-plan", sx, sy) == LEVEL_COLORS["error"]
    p.mouse.move(*_plan_to_page(tab, "#level-plan", sx, sy))
    tip = p.locator("#level-tip")
    tip.wait_for()
    detail = next(i["detail"] for i in check["issues"] if "A-1" in i["lamp_ids"])
    assert "A-1" in tip.inner_text() and detail[:40] in tip.inner_text()

    # An import with a bad row is refused whole, with the per-row report beside the rows.
    bad = tmp_path / "bad.csv"
    bad.write_text(
        "lamp_id,level,x,y,z,diameter_m,scheme,frequency_hz,duty\n"
        "B-1,0,1.0,3.0,2.8,0.15,pwm,2500,0.5\n"
        "B-2,0,2.0,3.0,2.8,0.15,pwm,3000,1.5\n"
    )
    p.set_input_files("#import-file", str(bad))
    p.locator("#import-summary").get_by_text("1 of 2 rows are invalid").wait_for()
    rows = p.locator("#import-table tbody tr")
    assert rows.count() == 2
    assert "error" in rows.nth(1).inner_text() and "duty" in rows.nth(1).inner_text()
    assert "B-2,0,2.0" in rows.nth(1).inner_text()
    tab.shot("level-import-report-desktop")
    good = tmp_path / "good.csv"
    good.write_text(
        "lamp_id,level,x,y,z,diameter_m,scheme,frequency_hz,duty\n"
        "B-1,0,1.0,3.0,2.8,0.15,pwm,2500,0.5\n"
        "B-2,0,2.0,3.0,2.8,0.15,pwm,3000,0.5\n"
    )
    p.set_input_files("#import-file", str(good))
    p.locator("#level-message").get_by_text("2 created").wait_for()
    p.wait_for_function("() => document.querySelector('#level-plan').dataset.lamps === '4'")
    assert p.locator("#lamp-table tbody tr").count() == 4

    # Export gives the lamps back as a file.
    with p.expect_download() as dl:
        p.click("#export-csv")
    text = Path(dl.value.path()).read_text()
    assert text.splitlines()[0].startswith("lamp_id") and "A-1" in text and "B-2" in text
    # GeoJSON out, and back in with upsert: every lamp updated, none created.
    with p.expect_download() as dl:
        p.click("#export-geojson")
    geojson = tmp_path / "site-lamps.geojson"
    geojson.write_text(Path(dl.value.path()).read_text())
    assert len(json.loads(geojson.read_text())["features"]) == 4
    p.select_option("#import-mode", "upsert")
    p.set_input_files("#import-file", str(geojson))
    p.locator("#level-message").get_by_text("0 created, 4 updated").wait_for()
    p.select_option("#import-mode", "create")

    # Move A-1 by dragging it on the plan; the service has it where it was dropped.
    p.get_by_role("button", name="A-1", exact=True).click()
    p.locator("#lamp-panel-title").get_by_text("Lamp A-1").wait_for()
    p.click("#lamp-move")
    start = _plan_to_page(tab, "#level-plan", *_on_screen(tab, "#level-plan", 1.0, 1.0))
    end = _plan_to_page(tab, "#level-plan", *_on_screen(tab, "#level-plan", 2.0, 2.0))
    p.mouse.move(*start)
    p.mouse.down()
    p.mouse.move((start[0] + end[0]) / 2, (start[1] + end[1]) / 2, steps=4)
    p.mouse.move(*end, steps=4)
    p.mouse.up()
    p.locator("#lamp-message").get_by_text("Lamp A-1 moved").wait_for()
    scale = _view(tab, "#level-plan")[0]
    with _admin(live) as admin:
        pos = admin.get("/v1/buildings/site/lamps/A-1").json()["position"]
    assert abs(pos["x"] - 2.0) < 2 / scale and abs(pos["y"] - 2.0) < 2 / scale, pos
    p.click("#lamp-move")

    # A new lamp can be placed by tapping the plan.
    p.click("#lamp-add")
    p.mouse.click(*_plan_to_page(tab, "#level-plan", *_on_screen(tab, "#level-plan", 3.5, 2.5)))
    p.locator("#lamp-message").get_by_text("Placed at").wait_for()
    assert abs(float(p.input_value("#lf-x")) - 3.5) < 2 / scale
    assert abs(float(p.input_value("#lf-y")) - 2.5) < 2 / scale
    p.fill("#lf-id", "C-1")
    p.select_option("#lf-scheme", "itf")
    p.fill("#lf-code", "36")
    p.click("#lamp-save")
    p.locator("#lamp-message").get_by_text("Lamp C-1 saved.").wait_for()
    with _admin(live) as admin:
        c1 = admin.get("/v1/buildings/site/lamps/C-1").json()
    assert c1["modulation"]["code"] == "36" and abs(c1["position"]["x"] - 3.5) < 2 / scale

    # Delete takes two presses.
    p.get_by_role("button", name="B-2", exact=True).click()
    p.locator("#lamp-panel-title").get_by_text("Lamp B-2").wait_for()
    p.click("#lamp-delete")
    p.click("#lamp-delete")
    p.locator("#lamp-message").get_by_text("Lamp B-2 deleted.").wait_for()
    with _admin(live) as admin:
        assert admin.get("/v1/buildings/site/lamps/B-2").status_code == 404
    tab.shot("level-desktop")

    # A second level, from the buildings list.
    tab.open("#/buildings")
    card = p.locator(".cards > li", has_text="id site")
    card.locator("summary", has_text="Add level").click()
    card.get_by_label("Short name").fill("1")
    card.get_by_role("button", name="Add level").click()
    p.get_by_role("link", name="Level 1 (1)").wait_for()
    with _admin(live) as admin:
        levels = admin.get("/v1/buildings/site/levels").json()["items"]
    assert [lv["ordinal"] for lv in levels] == [0, 1]

    phone = tabs(PHONE, 2.0)
    phone.sign_in(ADMIN_KEY)
    phone.page.wait_for_function(_LISTED)
    phone.shot("buildings-phone")
    phone.open("#/b/site/level/0")
    phone.page.wait_for_function(
        "() => document.querySelector('#level-plan').dataset.lamps === '4'"
    )
    phone.shot("level-phone")
    tab.assert_clean(allowed_statuses=(422,))
    phone.assert_clean()


def _plan_to_page(tab: Tab, canvas: str, sx: float, sy: float) -> tuple[float, float]:
    box = tab.page.locator(canvas).bounding_box()
    assert box is not None
    return box["x"] + sx, box["y"] + sy


def test_an_edit_changes_only_what_was_edited(tabs: Any, live: Live) -> None:
    lamp = {
        "lamp_id": "L-030",
        "level": 0,
        "position": {"x": 1.5, "y": 1.5, "z": 2.0},
        "diameter_m": 0.14,
        "modulation": {"scheme": "itf", "code": "58", "unit_hz": 10000, "quiet_units": 12},
    }
    with _admin(live) as admin:
        assert admin.post("/v1/buildings/lab/lamps", json=lamp).status_code == 201
    tab = tabs()
    tab.sign_in(ADMIN_KEY)
    tab.open("#/b/lab/level/0")
    p = tab.page
    p.get_by_role("button", name="L-030", exact=True).click()
    p.locator("#lamp-panel-title").get_by_text("Lamp L-030").wait_for()
    p.click("#lamp-save")
    p.locator("#lamp-message").get_by_text("Nothing changed.").wait_for()
    p.fill("#lf-z", "2.4")
    with p.expect_request("**/lamps/L-030") as sent:
        p.click("#lamp-save")
    assert sent.value.method == "PATCH" and json.loads(sent.value.post_data or "{}") == {
        "position": {"x": 1.5, "y": 1.5, "z": 2.4}
    }
    p.locator("#lamp-message").get_by_text("Lamp L-030 saved.").wait_for()
    p.fill("#lf-code", "60")
    # A survey check finishing meanwhile must not undo the edit in progress.
    with p.expect_response("**/survey:check"):
        p.click("#check-run")
    p.wait_for_timeout(200)
    assert p.input_value("#lf-code") == "60"
    with p.expect_response("**/lamps/L-030") as answer:
        p.click("#lamp-save")
    assert answer.value.status == 200
    with _admin(live) as admin:
        got = admin.get("/v1/buildings/lab/lamps/L-030").json()
    assert got["position"]["z"] == 2.4
    assert got["modulation"] == {
        "scheme": "itf",
        "code": "60",
        "unit_hz": 10000,
        "wide_ratio": 3,
        "quiet_units": 12,
    }
    tab.assert_clean()


def test_a_concurrent_edit_shows_the_conflict_message(tabs: Any, live: Live) -> None:
    a, b = tabs(), tabs()
    for tab in (a, b):
        tab.sign_in(ADMIN_KEY)
        tab.open("#/b/lab/level/0")
        tab.page.get_by_role("button", name="L-020", exact=True).click()
        tab.page.locator("#lamp-panel-title").get_by_text("Lamp L-020").wait_for()
    a.page.fill("#lf-z", "2.0")
    a.page.click("#lamp-save")
    a.page.locator("#lamp-message").get_by_text("Lamp L-020 saved.").wait_for()

    b.page.fill("#lf-z", "2.2")
    b.page.click("#lamp-save")
    b.page.locator("#lamp-message").get_by_text("Someone else changed lamp L-020").wait_for()
    with _admin(live) as admin:
        assert admin.get("/v1/buildings/lab/lamps/L-020").json()["position"]["z"] == 2.0
    b.shot("level-conflict-desktop")
    # Reload shows the other writer's version; the change can then be made again.
    b.page.click("#lamp-reload")
    b.page.wait_for_function("() => document.querySelector('#lf-z').value === '2'")
    b.page.fill("#lf-z", "2.2")
    b.page.click("#lamp-save")
    b.page.locator("#lamp-message").get_by_text("Lamp L-020 saved.").wait_for()
    a.assert_clean()
    b.assert_clean(allowed_statuses=(412,))


# --------------------------------------------------------------------------- frames


@pytest.fixture(scope="module")
def chen(live: Live, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """One rendered chen2024 frame, its building set up through the admin API."""
    root = tmp_path_factory.mktemp("chen")
    simulate("chen2024", root, seed=11, frames=True, limit=1)
    sc = json.loads((root / "scenario.json").read_text())
    bid = sc["building"]["building_id"]
    with _admin(live) as admin:
        assert admin.post("/v1/buildings", json=sc["building"]).status_code == 201
        for level in sc["levels"]:
            assert admin.post(f"/v1/buildings/{bid}/levels", json=level).status_code == 201
        for lamp in sc["lamps"]:
            assert admin.post(f"/v1/buildings/{bid}/lamps", json=lamp).status_code == 201
        # The lab's camera has the scenario's id: take the scenario's profile.
        cam = sc["camera"]
        r = admin.put(f"/v1/cameras/{cam['camera_id']}", json=cam, headers={"If-Match": "*"})
        assert r.status_code == 200, r.text
        cal = sc["calibration"]
        body = {"building_id": bid, "camera_id": sc["camera"]["camera_id"], **cal}
        assert admin.post("/v1/calibrations", json=body).status_code == 201
    line = json.loads((root / "truth.jsonl").read_text().splitlines()[0])
    return root, line


def _inspect(tab: Tab, root: Path, line: dict) -> dict:
    p = tab.page
    tab.open("#/frame")
    p.wait_for_selector("#ff-camera option[value=vivo-y3]", state="attached")
    p.select_option("#ff-building", line["meta"]["building_id"])
    p.select_option("#ff-camera", line["meta"]["camera_id"])
    p.select_option("#ff-algorithm", "all")
    euler = line["meta"]["orientation"]["euler_deg"]
    for k in ("yaw", "pitch", "roll"):
        p.fill(f"#ff-{k}", str(euler[k]))
    p.fill("#ff-height", str(line["meta"]["receiver_height_m"]))
    p.set_input_files("#ff-image", str(root / line["file"]))
    with p.expect_response("**/v1/locate/frame") as answer:
        p.click("#frame-form button[type=submit]")
    body = answer.value.json()
    sent = json.loads(
        answer.value.request.post_data_buffer.split(b'name="meta"\r\n\r\n')[1].split(b"\r\n")[0]
    )
    assert sent["receiver_height_m"] == line["meta"]["receiver_height_m"]
    assert sent["orientation"]["euler_deg"]["yaw"] == pytest.approx(euler["yaw"])
    p.locator("#frame-message").get_by_text("Located with").wait_for()
    p.wait_for_function("() => document.querySelector('#frame-plan').dataset.fixes !== '0'")
    p.wait_for_timeout(100)
    return body


def test_the_frame_inspector_overlays_the_detection_and_places_the_fix(
    tabs: Any, chen: tuple[Path, dict]
) -> None:
    root, line = chen
    tab = tabs()
    tab.sign_in(ADMIN_KEY)
    body = _inspect(tab, root, line)
    truth = line["truth"]
    seen = truth["features"][0]

    items = tab.page.locator("#detections li")
    assert items.count() == 1 + len(body["unidentified"])
    first = items.nth(0).inner_text()
    assert "lamp L-017, identified" in first and "ITF 47" in first and "decode score" in first
    # An ITF code has no competing reading: no margin, said so.
    assert body["lamps"][0]["decode_margin"] is None and "margin: no runner-up" in first

    # The overlay's outline and centre sit on the lamp where the renderer put it.
    scale = float(tab.page.eval_on_selector("#frame-canvas", "c => c.dataset.scale"))
    c = _centroid(tab, "#frame-canvas", IDENTIFIED, tol=30)
    assert c["n"] > 100, c
    u, v = c["u"] / scale, c["v"] / scale
    cu, cv = seen["projected_center_px"]
    assert math.hypot(u - cu, v - cv) < 4 / scale, ((u, v), (cu, cv))

    # The fix marker sits at the true position (within the fix's own error) on the plan.
    dot = _centroid(tab, "#frame-plan", FIX_DOT, tol=20)
    assert dot["n"] > 20, dot
    pscale, ox, oy = _view(tab, "#frame-plan")
    wx = (dot["u"] / dot["kx"] - ox) / pscale
    wy = (oy - dot["v"] / dot["ky"]) / pscale
    fix = body["position"]
    assert math.hypot(wx - fix["x"], wy - fix["y"]) < 2 / pscale
    t = truth["position"]
    assert math.hypot(wx - t["x"], wy - t["y"]) < 0.05 + 2 / pscale
    caption = tab.page.inner_text("#fix-caption")
    assert f"x {fix['x']:.3f} m" in caption and "95 % radius" in caption
    assert tab.page.locator("#estimates li").count() >= 2
    tab.shot("frame-desktop")

    phone = tabs(PHONE, 2.0)
    phone.sign_in(ADMIN_KEY)
    _inspect(phone, root, line)
    phone.shot("frame-phone")
    tab.assert_clean()
    phone.assert_clean()


def test_the_inspector_shows_each_detection_s_decode_margin(
    tabs: Any, live: Live, tmp_path: Path
) -> None:
    # A PWM frame (cheng2024, 2000 Hz) in a building with a second lamp at 2400 Hz: the
    # reading has a runner-up, and the margin over it is shown as the API states it.
    simulate("cheng2024", tmp_path, seed=5, frames=True, limit=1)
    sc = json.loads((tmp_path / "scenario.json").read_text())
    line = json.loads((tmp_path / "truth.jsonl").read_text().splitlines()[0])
    bid, cam = sc["building"]["building_id"], sc["camera"]
    decoy = {
        **sc["lamps"][0],
        "lamp_id": "DECOY",
        "position": {"x": 30.0, "y": 30.0, "z": 3.0},
        "modulation": {"scheme": "pwm", "frequency_hz": 2400.0, "duty": 0.5},
    }
    with _admin(live) as admin:
        assert admin.post("/v1/buildings", json=sc["building"]).status_code == 201
        assert admin.post(f"/v1/buildings/{bid}/levels", json=sc["levels"][0]).status_code == 201
        for lamp in [*sc["lamps"], decoy]:
            assert admin.post(f"/v1/buildings/{bid}/lamps", json=lamp).status_code == 201
        assert admin.post("/v1/cameras", json=cam).status_code == 201
    tab = tabs()
    tab.sign_in(ADMIN_KEY)
    p = tab.page
    tab.open(f"#/frame/{bid}")
    p.wait_for_selector(f"#ff-camera option[value={cam['camera_id']}]", state="attached")
    p.select_option("#ff-building", bid)
    p.select_option("#ff-camera", cam["camera_id"])
    for k, v in line["meta"]["orientation"]["euler_deg"].items():
        p.fill(f"#ff-{k}", str(v))
    p.set_input_files("#ff-image", str(tmp_path / line["file"]))
    with p.expect_response("**/v1/locate/frame") as answer:
        p.click("#frame-form button[type=submit]")
    body = answer.value.json()
    assert answer.value.status == 200, body
    margin = body["lamps"][0]["decode_margin"]
    assert margin is not None and margin > 0, body["lamps"]
    p.locator("#frame-message").get_by_text("Located with").wait_for()
    first = p.locator("#detections li").nth(0).inner_text()
    assert "lamp L-1, identified" in first
    assert f"margin {margin:.1f} nats over the runner-up" in first, first
    tab.shot("frame-margin-desktop")
    tab.assert_clean()


# --------------------------------------------------------------------------- scale


def test_first_paint_of_a_level_with_500_lamps(tabs: Any, live: Live) -> None:
    rows = [
        {
            "lamp_id": f"G-{i:03d}",
            "level": 0,
            "position": {"x": 2.0 * (i % 25), "y": 2.5 * (i // 25), "z": 3.0},
            "diameter_m": 0.15,
            "modulation": {"scheme": "pwm", "frequency_hz": 1000 + 37 * i, "duty": 0.5},
        }
        for i in range(500)
    ]
    with _admin(live) as admin:
        assert admin.post("/v1/buildings", json={"building_id": "big", "name": "Big"}).is_success
        assert admin.post("/v1/buildings/big/levels", json={"ordinal": 0, "short_name": "G"})
        r = admin.post("/v1/buildings/big/lamps:import", json=rows)
        assert r.status_code == 200, r.text
    tab = tabs()
    tab.sign_in(ADMIN_KEY)
    timings = []
    tab.open("#/b/big/level/0")
    for _ in range(3):
        # A fresh document each time (the key stays in the tab's sessionStorage), once the
        # previous page's survey check is done: a check still running on the service nearly
        # triples the paint (tests/benchmarks/bench_console_paint.py measures that case).
        tab.page.locator("#check-summary").get_by_text("lamps").wait_for(timeout=30_000)
        tab.page.reload()
        tab.page.wait_for_function(
            "() => performance.getEntriesByName('plan-painted').length > 0", timeout=30_000
        )
        assert tab.page.eval_on_selector("#level-plan", "c => c.dataset.lamps") == "500"
        timings.append(
            tab.page.evaluate("performance.getEntriesByName('plan-painted')[0].startTime")
        )
        # The check goes out only after the plan is on screen.
        assert tab.page.evaluate(_CHECK_AFTER_PAINT_JS), "survey:check was sent before the paint"
    # A benchmark print, not a timed assertion (the machine is shared).
    print(
        f"\nfirst meaningful paint, level with 500 lamps (navigation start -> plan on screen): "
        f"{', '.join(f'{t:.0f}' for t in timings)} ms; median {sorted(timings)[1]:.0f} ms "
        f"(target <= 1000 ms)"
    )
    tab.shot("level-500-desktop")

    # 2,000 lamps: the cost of one redraw while panning and zooming (a frame is 16.7 ms).
    more = [
        {
            **row,
            "lamp_id": f"H-{i:04d}",
            "position": {"x": 0.5 + 2.0 * (i % 50), "y": 60 + 2.5 * (i // 50), "z": 3.0},
        }
        for i, row in enumerate(rows * 3)
    ]
    with _admin(live) as admin:
        r = admin.post("/v1/buildings/big/lamps:import", json=more)
        assert r.status_code == 200, r.text
    tab.page.reload()
    tab.page.wait_for_function(
        "() => document.querySelector('#level-plan').dataset.lamps === '2000'"
    )
    paints = tab.page.evaluate(_PAN_ZOOM_JS)
    paints.sort()
    print(
        f"redraw of a level with 2000 lamps while panning/zooming (40 steps): median "
        f"{paints[len(paints) // 2]:.1f} ms, max {paints[-1]:.1f} ms (a frame: 16.7 ms)"
    )
    tab.shot("level-2000-desktop")
    tab.assert_clean()


_CHECK_AFTER_PAINT_JS = """() => {
  const painted = performance.getEntriesByName('plan-painted')[0].startTime;
  const checks = performance.getEntriesByType('resource').filter((e) => e.name.includes('survey:check'));
  return checks.every((e) => e.startTime >= painted);
}"""

_PAN_ZOOM_JS = """async () => {
  const c = document.querySelector('#level-plan');
  const keys = ['+', 'ArrowLeft', '+', 'ArrowUp', '-', 'ArrowRight', '-', 'ArrowDown'];
  const out = [];
  for (let i = 0; i < 40; i++) {
    await new Promise((done) => {
      c.addEventListener('plan-drawn', done, { once: true });
      c.dispatchEvent(new KeyboardEvent('keydown', { key: keys[i % keys.length], bubbles: true }));
    });
    out.push(Number(c.dataset.paintMs));
  }
  return out;
}"""


def test_the_console_works_from_the_keyboard(tabs: Any) -> None:
    tab = tabs()
    tab.sign_in(ADMIN_KEY)
    p = tab.page
    tab.open("#/b/lab/level/0")
    p.get_by_role("button", name="L-017", exact=True).wait_for()
    # A route change takes the focus to the view's heading (a screen reader announces it).
    assert p.evaluate("() => document.activeElement.id") == "level-title"
    # The skip link shows when focused and takes focus to the content.
    p.focus(".skip")
    assert p.eval_on_selector(".skip", "e => e.getBoundingClientRect().left") >= 0
    p.keyboard.press("Enter")
    assert p.evaluate("() => document.activeElement.id") == "main"
    # A lamp opens with Enter on its button; the focus is visible.
    button = p.get_by_role("button", name="L-017", exact=True)
    button.focus()
    p.keyboard.press("Enter")
    p.locator("#lamp-panel-title").get_by_text("Lamp L-017").wait_for()
    p.focus("#lf-z")
    p.keyboard.press("Shift+Tab")
    p.keyboard.press("Tab")
    outline = p.evaluate("() => getComputedStyle(document.activeElement).outlineStyle")
    assert outline == "solid"
    # The plan pans and zooms from the keyboard.
    p.focus("#level-plan")
    before = _view(tab, "#level-plan")
    p.keyboard.press("+")
    p.wait_for_timeout(100)
    p.keyboard.press("ArrowLeft")
    p.wait_for_timeout(100)
    after = _view(tab, "#level-plan")
    assert after[0] > before[0] * 1.2
    tab.assert_clean()


# --------------------------------------------------------------------------- accessibility

AXE = Path(__file__).parent / "vendor" / "axe.min.js"
AXE_SHA256 = "29348999450cdf2849a8e70b7912fc2da85a849da39c0d0d5394f51d4a9ed95c"


def _serious_violations(tab: Tab) -> list[str]:
    # Injected through the DevTools protocol: the page's own CSP (rightly) allows no inline
    # script, and the service never serves this file.
    if not tab.page.evaluate("() => typeof window.axe === 'object'"):
        tab.page.evaluate(AXE.read_text() + "\n;0")
    found = tab.page.evaluate(
        """async () => (await axe.run(document, {resultTypes: ['violations']})).violations
             .filter(v => v.impact === 'serious' || v.impact === 'critical')
             .map(v => `${v.impact} ${v.id}: ${v.help} (${v.nodes.map(n => n.target.join(' ')).slice(0, 5).join(', ')})`)"""
    )
    return list(found)


def test_no_serious_accessibility_violations_in_any_view(
    tabs: Any, chen: tuple[Path, dict]
) -> None:
    import hashlib

    assert hashlib.sha256(AXE.read_bytes()).hexdigest() == AXE_SHA256
    root, line = chen
    for viewport, scale in (({"width": 1366, "height": 900}, 1.0), (PHONE, 2.0)):
        tab = tabs(viewport, scale)
        tab.open()
        report = {"sign-in": _serious_violations(tab)}
        tab.sign_in(ADMIN_KEY)
        tab.page.get_by_role("link", name="Level G (0)").first.wait_for()
        report["buildings"] = _serious_violations(tab)
        tab.open("#/b/lab/level/0")
        tab.page.get_by_role("button", name="L-017", exact=True).click()
        tab.page.locator("#lamp-panel-title").get_by_text("Lamp L-017").wait_for()
        report["level"] = _serious_violations(tab)
        _inspect(tab, root, line)
        report["frame"] = _serious_violations(tab)
        tab.open("#/b/lab/fixes")
        tab.page.locator("#fixes-message").get_by_text("fixes in the last").wait_for()
        report["fixes"] = _serious_violations(tab)
        assert not any(report.values()), report
        # The checker is live: an input without a label is caught.
        tab.page.evaluate(
            "() => document.querySelector('main').append(document.createElement('input'))"
        )
        assert any(" label:" in v for v in _serious_violations(tab))
        tab.assert_clean()


# --------------------------------------------------------------------------- more views


def test_a_frame_of_a_lamp_the_building_lacks_shows_the_detection_as_unidentified(
    tabs: Any, live: Live, chen: tuple[Path, dict]
) -> None:
    root, line = chen
    with _admin(live) as admin:
        assert admin.post("/v1/buildings", json={"building_id": "dark", "name": "Dark"})
        assert admin.post("/v1/buildings/dark/levels", json={"ordinal": 0, "short_name": "G"})
        lamp = {
            "lamp_id": "P-1",
            "level": 0,
            "position": {"x": 0.5, "y": 0.5, "z": 2.0},
            "diameter_m": 0.14,
            "modulation": {"scheme": "itf", "code": "12"},
        }
        assert admin.post("/v1/buildings/dark/lamps", json=lamp).status_code == 201
    tab = tabs()
    tab.sign_in(ADMIN_KEY)
    p = tab.page
    tab.open("#/frame")
    p.wait_for_selector("#ff-building option[value=dark]", state="attached")
    p.select_option("#ff-building", "dark")
    p.select_option("#ff-camera", "vivo-y3")
    p.set_input_files("#ff-image", str(root / line["file"]))
    with p.expect_response("**/v1/locate/frame") as answer:
        p.click("#frame-form button[type=submit]")
    problem = answer.value.json()
    # The frame's lamp sends ITF 47; the building's only lamp sends 12.
    assert answer.value.status in (404, 422) and problem["unidentified"], problem
    p.locator("#frame-message").get_by_text("No fix:").wait_for()
    assert problem["detail"] in p.inner_text("#frame-message")
    item = p.locator("#detections li").nth(0).inner_text()
    assert f"not used: {problem['unidentified'][0]['reason']}" in item
    assert p.inner_text("#fix-caption") == "No fix."
    # Drawn in the colour of detections the fix does not use, where the lamp is.
    scale = float(p.eval_on_selector("#frame-canvas", "c => c.dataset.scale"))
    c = _centroid(tab, "#frame-canvas", (255, 145, 0), tol=30)
    assert c["n"] > 30, c
    cu, cv = line["truth"]["features"][0]["projected_center_px"]
    assert math.hypot(c["u"] / scale - cu, c["v"] / scale - cv) < 6 / scale
    assert _centroid(tab, "#frame-canvas", IDENTIFIED, tol=30)["n"] == 0
    tab.shot("frame-unidentified-desktop")
    tab.assert_clean(allowed_statuses=(answer.value.status,))


def test_the_fixes_view_puts_logged_fixes_on_the_plan(
    tabs: Any, live: Live, chen: tuple[Path, dict]
) -> None:
    root, line = chen
    bid = line["meta"]["building_id"]
    with _admin(live) as admin:
        r = admin.put(f"/v1/buildings/{bid}/privacy", json={"fix_log_enabled": True})
        assert r.status_code == 200, r.text
        r = admin.post(
            "/v1/locate/frame",
            files={"image": ("f.jpg", (root / line["file"]).read_bytes(), "image/jpeg")},
            data={"meta": json.dumps(line["meta"])},
            headers={"X-Device-ID": "tablet-1"},
        )
        assert r.status_code == 200, r.text
        fix = r.json()["position"]
    tab = tabs()
    tab.sign_in(ADMIN_KEY)
    p = tab.page
    tab.open(f"#/b/{bid}/fixes")
    p.locator("#fixes-message").get_by_text("with a position").wait_for()
    assert int(p.eval_on_selector("#fixes-plan", "c => c.dataset.fixes")) >= 1
    assert p.locator("#fixes-table tbody tr").count() >= 1
    # The device filter is the API's: another device has none.
    p.fill("#fx-device", "tablet-1")
    p.click("#fixes-form button[type=submit]")
    p.locator("#fixes-message").get_by_text("1 fixes").wait_for()
    sx, sy = _on_screen(tab, "#fixes-plan", fix["x"], fix["y"])
    assert _pixel(tab, "#fixes-plan", sx, sy) == (173, 20, 87)  # the fix colour, #ad1457
    # The heat map tints the fix's 0.5 m square by its stated radius (< 5 cm: green).
    assert p.eval_on_selector("#fixes-plan", "c => c.dataset.cells") == "1"
    corner = _on_screen(tab, "#fixes-plan", 0.48, 0.48)
    r, g, b = _pixel(tab, "#fixes-plan", *corner)
    assert g > r + 40 and g > b + 40, (r, g, b)
    outside = _on_screen(tab, "#fixes-plan", 0.73, 0.21)
    assert _pixel(tab, "#fixes-plan", *outside) == (255, 255, 255)
    tab.shot("fixes-desktop")
    # A logged frame fix keeps its features: the inspector re-runs them through /v1/locate.
    p.get_by_role("button", name="Inspect the features").first.click()
    p.locator("#frame-message").get_by_text("located again with").wait_for()
    assert "lamp L-017, identified" in p.locator("#detections li").nth(0).inner_text()
    assert f"x {fix['x']:.3f} m, y {fix['y']:.3f} m" in p.inner_text("#fix-caption")
    assert _centroid(tab, "#frame-canvas", IDENTIFIED, tol=30)["n"] > 50
    tab.shot("frame-from-fix-log-desktop")
    tab.open(f"#/b/{bid}/fixes")
    p.locator("#fixes-message").get_by_text("with a position").wait_for()
    p.fill("#fx-device", "someone-else")
    p.click("#fixes-form button[type=submit]")
    p.locator("#fixes-message").get_by_text("0 fixes").wait_for()
    phone = tabs(PHONE, 2.0)
    phone.sign_in(ADMIN_KEY)
    phone.open(f"#/b/{bid}/fixes")
    phone.page.locator("#fixes-message").get_by_text("with a position").wait_for()
    phone.shot("fixes-phone")
    tab.assert_clean()
    phone.assert_clean()


def test_a_kept_frame_is_picked_from_the_fix_log_and_run_again(
    tabs: Any, live: Live, chen: tuple[Path, dict]
) -> None:
    """A building that stores raw frames: the fix log offers the frame itself, which the
    inspector fetches and sends again through the frame path with the meta it came with,
    then (another algorithm chosen, no file) sends again as it is."""
    root, line = chen
    bid = line["meta"]["building_id"]
    with _admin(live) as admin:
        body = {"fix_log_enabled": True, "store_raw_frames": True}
        assert admin.put(f"/v1/buildings/{bid}/privacy", json=body).status_code == 200
        r = admin.post(
            "/v1/locate/frame",
            files={"image": ("f.jpg", (root / line["file"]).read_bytes(), "image/jpeg")},
            data={"meta": json.dumps(line["meta"])},
            headers={"X-Device-ID": "tablet-kept"},
        )
        assert r.status_code == 200, r.text
        first = r.json()
        rid = r.headers["X-Request-ID"]
        logged = admin.get(f"/v1/buildings/{bid}/fixes", params={"device_id": "tablet-kept"})
        assert [f["frame_stored"] for f in logged.json()["items"]] == [True]
    tab = tabs()
    tab.sign_in(ADMIN_KEY)
    p = tab.page
    tab.open(f"#/b/{bid}/fixes")
    p.fill("#fx-device", "tablet-kept")
    p.click("#fixes-form button[type=submit]")
    p.locator("#fixes-message").get_by_text("1 fixes").wait_for()
    with p.expect_response("**/v1/locate/frame") as answer:
        p.get_by_role("button", name="Inspect the frame").click()
    p.locator("#frame-message").get_by_text("The kept frame of the fix of").wait_for()
    assert any(u.endswith(f"/fixes/{rid}/frame") for u in tab.urls)
    # The same frame and meta: the same fix as the phone got.
    again = answer.value.json()
    assert again["position"] == first["position"]
    sent = answer.value.request.post_data_buffer
    assert (root / line["file"]).read_bytes() in sent
    meta = json.loads(sent.split(b'name="meta"\r\n\r\n')[1].split(b"\r\n")[0])
    assert meta["camera_id"] == line["meta"]["camera_id"] and meta["orientation"]
    # The real frame is drawn under the overlay (not the blank of a features-only re-run).
    import cv2

    height, width = cv2.imread(str(root / line["file"])).shape[:2]
    drawn = p.eval_on_selector("#frame-canvas", "c => [c.dataset.width, c.dataset.height]")
    assert drawn == [str(width), str(height)]
    assert _centroid(tab, "#frame-canvas", IDENTIFIED, tol=30)["n"] > 100
    assert "lamp L-017, identified" in p.locator("#detections li").nth(0).inner_text()
    fix = first["position"]
    assert f"x {fix['x']:.3f} m, y {fix['y']:.3f} m" in p.inner_text("#fix-caption")
    # The form holds the meta it was sent with; the kept frame stays in use for "Locate".
    assert p.input_value("#ff-camera") == line["meta"]["camera_id"]
    assert "Using the kept frame" in p.inner_text("#ff-image-note")
    tab.shot("frame-kept-desktop")
    p.select_option("#ff-algorithm", "all")
    with p.expect_response("**/v1/locate/frame") as rerun:
        p.click("#frame-form button[type=submit]")
    assert len(rerun.value.json()["estimates"]) >= 2
    p.locator("#frame-message").get_by_text("Located with").wait_for()
    p.wait_for_function("() => document.querySelectorAll('#estimates li').length >= 2")
    tab.assert_clean()


def test_the_north_arrow_follows_the_georeference(tabs: Any, live: Live) -> None:
    with _admin(live) as admin:
        assert admin.post("/v1/buildings", json={"building_id": "geo", "name": "Geo"})
        assert admin.post("/v1/buildings/geo/levels", json={"ordinal": 0, "short_name": "G"})
        geo = {"origin_lat": 47.0, "origin_lon": 8.0, "rotation_deg": 90.0}
        r = admin.put("/v1/buildings/geo/georeference", json=geo, headers={"If-Match": "*"})
        assert r.status_code == 200, r.text
    tab = tabs()
    tab.sign_in(ADMIN_KEY)
    tab.open("#/b/geo/level/0")
    p = tab.page
    p.wait_for_function("() => document.querySelector('#level-plan').dataset.north === '90'")
    d = p.eval_on_selector("#level-plan", "c => ({...c.dataset})")
    cx, cy = float(d["northX"]), float(d["northY"])
    # +y points east, so north is the plan's -x: the arrow's head is on the left.
    dark = _pixel(tab, "#level-plan", cx - 13, cy - 4)
    light = _pixel(tab, "#level-plan", cx + 13, cy - 4)
    assert max(dark) < 80 and min(light) > 200, (dark, light)
    tab.assert_clean()


# --------------------------------------------------------------------------- evaluation report


def _eval_files(root: Path) -> tuple[Path, Path]:
    """A report.json and results.jsonl written by the evaluator's own code: 20 frames on a
    grid from (0.05, 0.05) m with 1 cm error (auto) and 20 from (2.05, 2.05) m with 30 cm,
    conic-pose twice as wrong."""
    from client.evaluate.records import EstimateResult, FrameResult
    from client.evaluate.report import build_report, write_report

    results = []
    for i in range(40):
        base, err = (0.05, 0.01) if i < 20 else (2.05, 0.30)
        tx, ty = base + 0.1 * (i % 5), base + 0.1 * (i % 20 // 5)
        estimates = tuple(
            EstimateResult(name, (tx + k * err, ty, 1.0), 0.5, k * err, k * err)
            for name, k in (("auto", 1), ("conic-pose", 2))
        )
        results.append(
            FrameResult(
                f"f{i:02d}", "best", "all", "features", {}, (tx, ty, 1.0), True, estimates=estimates
            )
        )
    report_json, _ = write_report(build_report(results, meta={"dataset_name": "two-rooms"}), root)
    jsonl = root / "results.jsonl"
    jsonl.write_text("".join(json.dumps(r.to_json()) + "\n" for r in results))
    return report_json, jsonl


def test_the_report_view_draws_the_error_cdf_and_the_error_map(tabs: Any, tmp_path: Path) -> None:
    report_json, jsonl = _eval_files(tmp_path)
    report = json.loads(report_json.read_text())
    tab = tabs()
    tab.sign_in(ADMIN_KEY)
    p = tab.page
    tab.open("#/report")
    p.wait_for_selector("#view-report:not([hidden])")
    p.set_input_files("#rp-files", [str(report_json), str(jsonl)])
    p.locator("#report-message").get_by_text("results.jsonl: 40 results").wait_for()
    p.wait_for_function("() => Number(document.querySelector('#report-plan').dataset.cells) > 0")
    cdf = p.eval_on_selector(
        "#report-cdf", "c => ({...c.dataset, w: c.clientWidth, h: c.clientHeight})"
    )
    assert cdf["curves"] == "auto:40,conic-pose:40"

    # The auto CDF climbs from 0 to 0.5 at 1 cm (half the errors are 1 cm): the curve's
    # colour is there, a quarter of the way up.
    top, pad_l, pad_r = float(cdf["top"]), float(cdf["padL"]), float(cdf["padR"])
    pad_t, pad_b = float(cdf["padT"]), float(cdf["padB"])
    sx = pad_l + 1.0 / top * (cdf["w"] - pad_l - pad_r)
    sy = cdf["h"] - pad_b - 0.25 * (cdf["h"] - pad_t - pad_b)
    assert _pixel(tab, "#report-cdf", sx, sy) == (11, 87, 208)

    # The map: the 1 cm square is green, the 30 cm square red, each where its frames were.
    p.wait_for_timeout(100)
    green = _pixel(tab, "#report-plan", *_on_screen(tab, "#report-plan", 0.235, 0.265))
    red = _pixel(tab, "#report-plan", *_on_screen(tab, "#report-plan", 2.235, 2.265))
    assert all(abs(a - b) <= 8 for a, b in zip(green, (131, 184, 142), strict=True)), green
    assert all(abs(a - b) <= 8 for a, b in zip(red, (221, 126, 126), strict=True)), red

    # The table is report.json's, row for row.
    row = next(r for r in report["rows"] if r["grouping"] == [] and r["algorithm"] == "auto")
    cells = p.locator("#report-table tr[data-algorithm=auto] td").all_inner_texts()
    assert cells[3] == f"{row['horizontal']['median_cm']:.2f}"
    assert cells[0] == "40"
    # Another algorithm on the map: conic-pose's 60 cm square is red too, its 2 cm one
    # yellow-green.
    p.select_option("#rp-algorithm", "conic-pose")
    p.locator("#report-map-caption").get_by_text("conic-pose").wait_for()
    p.wait_for_timeout(100)
    light = _pixel(tab, "#report-plan", *_on_screen(tab, "#report-plan", 0.235, 0.265))
    assert all(abs(a - b) <= 8 for a, b in zip(light, (183, 213, 152), strict=True)), light
    assert not _serious_violations(tab)
    tab.shot("report-desktop")
    # The files were read in the browser: no request carried them anywhere.
    assert not [u for u in tab.urls if "report" in u and not u.endswith("/console/js/report.js")]
    tab.assert_clean()

    phone = tabs(PHONE, 2.0)
    phone.sign_in(ADMIN_KEY)
    phone.open("#/report")
    phone.page.wait_for_selector("#view-report:not([hidden])")
    phone.page.set_input_files("#rp-files", [str(report_json), str(jsonl)])
    phone.page.locator("#report-message").get_by_text("40 results").wait_for()
    assert not _serious_violations(phone)
    phone.shot("report-phone")
    phone.assert_clean()


def test_a_report_published_by_onelamp_eval_is_listed_and_drawn(
    tabs: Any, live: Live, tmp_path: Path
) -> None:
    """``onelamp eval --publish``'s own request (client/evaluate/publish.py) stores the run;
    the report view lists the building's reports and draws one as it draws local files."""
    from client import OneLampClient
    from client.evaluate.publish import publish_report

    report_json, _ = _eval_files(tmp_path)
    report = json.loads(report_json.read_text())
    with _admin(live) as admin:
        r = admin.post("/v1/buildings", json={"building_id": "eval-room", "name": "Eval room"})
        assert r.status_code == 201, r.text
    with OneLampClient(live.url, ADMIN_KEY) as client:
        done = publish_report(client, "eval-room", tmp_path, name="two rooms, best")
    assert done["result_count"] == 40
    tab = tabs()
    tab.sign_in(ADMIN_KEY)
    p = tab.page
    tab.open("#/report")
    p.wait_for_selector("#rp-building option[value=eval-room]", state="attached")
    p.select_option("#rp-building", "eval-room")
    item = p.locator(f"#rp-published li[data-report='{done['report_id']}']")
    item.wait_for()
    assert "two rooms, best" in item.inner_text() and "40 results" in item.inner_text()
    item.get_by_role("button", name="Open the report two rooms, best").click()
    p.locator("#report-message").get_by_text("Published report").wait_for()
    p.wait_for_function("() => Number(document.querySelector('#report-plan').dataset.cells) > 0")
    curves = p.eval_on_selector("#report-cdf", "c => c.dataset.curves")
    assert curves == "auto:40,conic-pose:40"
    p.wait_for_timeout(100)
    green = _pixel(tab, "#report-plan", *_on_screen(tab, "#report-plan", 0.235, 0.265))
    red = _pixel(tab, "#report-plan", *_on_screen(tab, "#report-plan", 2.235, 2.265))
    assert all(abs(a - b) <= 8 for a, b in zip(green, (131, 184, 142), strict=True)), green
    assert all(abs(a - b) <= 8 for a, b in zip(red, (221, 126, 126), strict=True)), red
    row = next(r for r in report["rows"] if r["grouping"] == [] and r["algorithm"] == "auto")
    cells = p.locator("#report-table tr[data-algorithm=auto] td").all_inner_texts()
    assert cells[3] == f"{row['horizontal']['median_cm']:.2f}"
    assert not _serious_violations(tab)
    tab.shot("report-published-desktop")
    tab.assert_clean()

    phone = tabs(PHONE, 2.0)
    phone.sign_in(ADMIN_KEY)
    phone.open("#/report")
    phone.page.wait_for_selector("#rp-building option[value=eval-room]", state="attached")
    phone.page.select_option("#rp-building", "eval-room")
    phone.page.locator("#rp-published li button").first.click()
    phone.page.locator("#report-message").get_by_text("Published report").wait_for()
    phone.shot("report-published-phone")
    phone.assert_clean()


def test_a_published_report_is_deleted_after_a_second_press_and_a_gone_one_is_said(
    tabs: Any, live: Live, tmp_path: Path
) -> None:
    """Issue 15: the report view listed published reports but could not delete one. A survey
    key deletes with two presses (the first only arms the button); a report deleted meanwhile
    by someone else is said to be gone, and a locate key sees no list to delete from."""
    from client import OneLampClient
    from client.evaluate.publish import publish_report

    _eval_files(tmp_path)
    with _admin(live) as admin:
        r = admin.post("/v1/buildings", json={"building_id": "del-room", "name": "Delete room"})
        assert r.status_code == 201, r.text
        r = admin.post("/v1/keys", json={"name": "reports", "scopes": ["survey"]})
        assert r.status_code == 201, r.text
        secret = r.json()["secret"]
    with OneLampClient(live.url, ADMIN_KEY) as client:
        kept = publish_report(client, "del-room", tmp_path, name="kept run")
        first = publish_report(client, "del-room", tmp_path, name="first run")
        gone = publish_report(client, "del-room", tmp_path, name="gone run")
    base = "/v1/buildings/del-room/reports"
    tab = tabs()
    tab.sign_in(secret)
    p = tab.page
    tab.open("#/report")
    p.wait_for_selector("#rp-building option[value=del-room]", state="attached")
    p.select_option("#rp-building", "del-room")
    item = p.locator(f"#rp-published li[data-report='{first['report_id']}']")
    delete = item.get_by_role("button", name="Delete the report first run")
    delete.click()
    item.get_by_role("button", name="Press again to delete the report first run").wait_for()
    with _admin(live) as admin:  # one press deletes nothing
        assert admin.get(f"{base}/{first['report_id']}").status_code == 200
    with p.expect_response(f"**{base}/{first['report_id']}") as answer:
        item.get_by_role("button", name="Press again to delete the report first run").click()
    assert answer.value.status == 204
    p.locator("#report-message").get_by_text("Published report “first run” deleted.").wait_for()
    item.wait_for(state="detached")
    with _admin(live) as admin:
        assert admin.get(f"{base}/{first['report_id']}").status_code == 404
        # Someone else deletes a report this page still lists.
        assert admin.delete(f"{base}/{gone['report_id']}").status_code == 204
    item = p.locator(f"#rp-published li[data-report='{gone['report_id']}']")
    item.get_by_role("button", name="Delete the report gone run").click()
    item.get_by_role("button", name="Press again to delete the report gone run").click()
    p.locator("#report-message").get_by_text(
        "The report “gone run” is no longer there (someone deleted it already)"
    ).wait_for()
    assert "error" in (p.get_attribute("#report-message", "class") or "")
    item.wait_for(state="detached")
    assert p.locator("#rp-published li").count() == 1
    assert p.locator(f"#rp-published li[data-report='{kept['report_id']}']").count() == 1
    assert not _serious_violations(tab)
    tab.shot("report-delete-desktop")
    # /v1/ping's 403 (a survey key) and the gone report's 404, both on purpose.
    tab.assert_clean(allowed_statuses=(403, 404))

    reader = tabs()
    reader.open()
    reader.page.fill("#signin-key", live.locate_key)
    reader.page.click("#signin-form button[type=submit]")
    reader.page.wait_for_selector("#view-frame:not([hidden])")
    reader.open("#/report")
    reader.page.wait_for_selector("#view-report:not([hidden])")
    assert not reader.page.is_visible("#rp-building-row")
    assert not reader.page.is_visible("#rp-published-panel")
    assert reader.page.locator("#rp-published button.danger").count() == 0
    assert not [u for u in reader.urls if "/reports" in u]
    reader.assert_clean()


def test_the_report_view_refuses_a_file_that_is_not_a_report(tabs: Any, tmp_path: Path) -> None:
    bad = tmp_path / "notes.json"
    bad.write_text('{"hello": "world"}')
    tab = tabs()
    tab.sign_in(ADMIN_KEY)
    tab.open("#/report")
    # The view shows once its module is loaded and has wired its inputs.
    tab.page.wait_for_selector("#view-report:not([hidden])")
    tab.page.set_input_files("#rp-files", str(bad))
    tab.page.locator("#report-message").get_by_text("not an evaluation report.json").wait_for()
    tab.assert_clean()


# --------------------------------------------------------------------------- floor plan


def test_a_floor_plan_image_placed_by_control_points_is_seen_by_every_installer(
    tabs: Any, live: Live, tmp_path: Path
) -> None:
    import cv2
    import numpy as np

    # A 400 x 300 px plan, white with a red room at pixels (50..120, 40..90); 2 cm per pixel,
    # its top-left corner at (0, 6) m: x = 0.02 u, y = 6 - 0.02 v.
    img = np.full((300, 400, 3), 255, np.uint8)
    cv2.rectangle(img, (50, 40), (120, 90), (0, 0, 255), -1)
    png = tmp_path / "plan.png"
    png.write_bytes(cv2.imencode(".png", img)[1].tobytes())
    with _admin(live) as admin:
        assert admin.post("/v1/buildings", json={"building_id": "fp", "name": "Plan"}).is_success
        assert admin.post("/v1/buildings/fp/levels", json={"ordinal": 0, "short_name": "G"})
    tab = tabs()
    tab.sign_in(ADMIN_KEY)
    p = tab.page
    tab.open("#/b/fp/level/0")
    # The upload waits until the level's own plan (none) is known.
    p.wait_for_selector("#floor-file:not([disabled])", state="attached")
    assert "No floor plan" in p.inner_text("#floor-summary")
    p.set_input_files("#floor-file", str(png))
    p.locator("#floor-message").get_by_text("plan.png stored").wait_for()
    assert "400 × 300 px PNG, not placed yet" in p.inner_text("#floor-summary")

    # Point 1's pixel from a tap on the image, point 2's position from a tap on the plan.
    p.click("#floor-points tbody tr:nth-child(1) input[data-key=u]")
    thumb_k = float(p.eval_on_selector("#floor-thumb", "c => c.dataset.scale"))
    p.click("#floor-thumb", position={"x": 100 * thumb_k, "y": 50 * thumb_k})
    u = float(p.input_value("#floor-points tbody tr:nth-child(1) input[data-key=u]"))
    assert abs(u - 100) <= 1 / thumb_k + 0.1
    p.click("#floor-points tbody tr:nth-child(2) input[data-key=u]")
    sx, sy = _on_screen(tab, "#level-plan", 2.0, 3.0)
    p.click("#level-plan", position={"x": sx, "y": sy})
    x = float(p.input_value("#floor-points tbody tr:nth-child(2) input[data-key=x]"))
    scale = _view(tab, "#level-plan")[0]
    assert abs(x - 2.0) <= 1.5 / scale
    for row, values in ((1, (0, 0, 0, 6)), (2, (400, 300, 8, 0))):
        for key, value in zip("uvxy", values, strict=True):
            p.fill(f"#floor-points tbody tr:nth-child({row}) input[data-key={key}]", str(value))
    with p.expect_response("**/floor-plan/placement") as answer:
        p.click("#floor-place")
    assert answer.value.status == 200
    p.locator("#floor-summary").get_by_text("placed (similarity)").wait_for()
    assert "only fix the fit" in p.inner_text("#floor-summary")
    assert "2.00 cm per pixel" in p.inner_text("#floor-summary")

    def red_room(t: Tab) -> tuple[int, int, int]:
        t.page.wait_for_function(
            "() => document.querySelector('#level-plan').dataset.floorPlan === 'placed'"
        )
        t.page.wait_for_timeout(100)
        return _pixel(t, "#level-plan", *_on_screen(t, "#level-plan", 1.71, 4.69))

    # The room is drawn where the fit puts it: pixel (85, 65) -> (1.7, 4.7) m.
    r, g, b = red_room(tab)
    assert r > 230 and g < 110 and b < 110, (r, g, b)
    # Nothing sticks out of the page (the point table scrolls within its panel).
    assert p.evaluate("document.documentElement.scrollWidth <= innerWidth")
    tab.shot("level-floor-plan-desktop")

    # Stored by the service: another installer's tab shows the same plan.
    other = tabs(PHONE, 2.0)
    other.sign_in(ADMIN_KEY)
    other.open("#/b/fp/level/0")
    r, g, b = red_room(other)
    assert r > 230 and g < 110 and b < 110, (r, g, b)
    other.shot("level-floor-plan-phone")

    # A third point clicked half a metre off: every point's residual, and the RMS.
    p.click("#floor-add-point")
    for key, value in zip("uvxy", (400, 0, 8.5, 6), strict=True):
        p.fill(f"#floor-points tbody tr:nth-child(3) input[data-key={key}]", str(value))
    p.click("#floor-place")
    p.locator("#floor-summary").get_by_text("RMS residual").wait_for()
    residuals = p.locator("#floor-points tbody tr td.num").all_inner_texts()
    assert len(residuals) == 3 and all(float(v) > 0 for v in residuals), residuals
    assert float(residuals[2]) == max(float(v) for v in residuals)
    assert not _serious_violations(tab)

    # The other tab's copy is stale now: its removal is refused with the conflict message.
    other.page.click("#floor-delete")
    other.page.locator("#floor-message").get_by_text("Someone else changed").wait_for()
    p.click("#floor-delete")
    p.locator("#floor-message").get_by_text("Floor plan removed").wait_for()
    p.wait_for_function("() => document.querySelector('#level-plan').dataset.floorPlan === 'none'")
    tab.assert_clean()
    other.assert_clean(allowed_statuses=(412,))


def test_a_placed_floor_plan_is_dragged_into_place(tabs: Any, live: Live, tmp_path: Path) -> None:
    """Drag-to-place: the image follows the pointer on the level plan, and the drop stores a
    placement whose every control point moved by the drag (the fit moves by exactly it)."""
    import cv2
    import numpy as np

    img = np.full((300, 400, 3), 255, np.uint8)
    cv2.rectangle(img, (50, 40), (120, 90), (0, 0, 255), -1)
    png = cv2.imencode(".png", img)[1].tobytes()
    # Placed 1 m west and 2 m north of where it belongs (x = 0.02 u, y = 6 - 0.02 v).
    points = [{"pixel": [0, 0], "position": [-1, 8]}, {"pixel": [400, 300], "position": [7, 2]}]
    base = "/v1/buildings/fpd/levels/0/floor-plan"
    with _admin(live) as admin:
        assert admin.post("/v1/buildings", json={"building_id": "fpd", "name": "Drag"}).is_success
        assert admin.post("/v1/buildings/fpd/levels", json={"ordinal": 0, "short_name": "G"})
        r = admin.put(f"{base}/image", content=png, headers={"Content-Type": "image/png"})
        assert r.status_code == 201, r.text
        r = admin.put(
            f"{base}/placement",
            json={"control_points": points},
            headers={"If-Match": r.headers["ETag"]},
        )
        assert r.status_code == 200, r.text
    tab = tabs()
    tab.sign_in(ADMIN_KEY)
    p = tab.page
    tab.open("#/b/fpd/level/0")
    p.wait_for_function(
        "() => document.querySelector('#level-plan').dataset.floorPlan === 'placed'"
    )
    p.click("#floor-drag")
    assert p.get_attribute("#floor-drag", "aria-pressed") == "true"
    p.wait_for_timeout(100)
    box = p.locator("#level-plan").bounding_box()
    assert box is not None
    # Grab the red room's centre, (0.7, 6.7) m as placed, and let it go at (1.7, 4.7) m.
    start = _on_screen(tab, "#level-plan", 0.7, 6.7)
    assert _pixel(tab, "#level-plan", *start)[0] > 230
    end = _on_screen(tab, "#level-plan", 1.7, 4.7)
    p.mouse.move(box["x"] + start[0], box["y"] + start[1])
    p.mouse.down()
    for k in range(1, 11):
        t = k / 10
        p.mouse.move(
            box["x"] + start[0] + t * (end[0] - start[0]),
            box["y"] + start[1] + t * (end[1] - start[1]),
        )
    with p.expect_response("**/floor-plan/placement") as answer:
        p.mouse.up()
    assert answer.value.status == 200, answer.value.text()
    sent = json.loads(answer.value.request.post_data or "{}")
    scale = _view(tab, "#level-plan")[0]
    for before, after in zip(points, sent["control_points"], strict=True):
        assert after["pixel"] == before["pixel"]
        assert abs(after["position"][0] - before["position"][0] - 1.0) <= 1.5 / scale
        assert abs(after["position"][1] - before["position"][1] + 2.0) <= 1.5 / scale
    p.locator("#floor-message").get_by_text("placement stored").wait_for()
    p.wait_for_timeout(100)
    r, g, b = _pixel(tab, "#level-plan", *_on_screen(tab, "#level-plan", 1.7, 4.7))
    assert r > 230 and g < 110 and b < 110, (r, g, b)
    # Stored: the service's fit now puts pixel (85, 65) at (1.7, 4.7) m.
    with _admin(live) as admin:
        m = np.array(admin.get(base).json()["fit"]["matrix"])
    assert np.allclose(m @ [85, 65, 1], [1.7, 4.7], atol=1.5 / scale)
    tab.shot("level-floor-plan-dragged-desktop")
    # From the keyboard: Shift+arrow on the plan nudges the image by ten screen pixels.
    p.focus("#level-plan")
    with p.expect_response("**/floor-plan/placement") as nudged:
        p.keyboard.press("Shift+ArrowRight")
    moved = json.loads(nudged.value.request.post_data or "{}")["control_points"][0]["position"]
    assert moved[0] - sent["control_points"][0]["position"][0] == pytest.approx(
        10 / scale, abs=1e-3
    )
    p.locator("#floor-message").get_by_text("placement stored").wait_for()
    tab.assert_clean()


def _handles(tab: Tab) -> dict[str, tuple[float, float]]:
    """The floor-plan image's handles on the level plan (CSS pixels), as last drawn."""
    raw = tab.page.eval_on_selector("#level-plan", "c => c.dataset.handles || null")
    assert raw, "no image handles drawn"
    return {k: tuple(float(v) for v in xy.split(",")) for k, xy in json.loads(raw).items()}  # type: ignore[misc]


def _drag(tab: Tab, start: tuple[float, float], points: list[tuple[float, float]]) -> Any:
    """Press at `start` on the level plan, move through `points`, let go; the placement PUT."""
    p = tab.page
    box = p.locator("#level-plan").bounding_box()
    assert box is not None
    p.mouse.move(box["x"] + start[0], box["y"] + start[1])
    p.mouse.down()
    for x, y in points:
        p.mouse.move(box["x"] + x, box["y"] + y)
    with p.expect_response("**/floor-plan/placement") as answer:
        p.mouse.up()
    assert answer.value.status == 200, answer.value.text()
    p.locator("#floor-message").get_by_text("placement stored").wait_for()
    return answer.value


def test_a_placed_floor_plan_is_turned_and_scaled_by_its_handles(
    tabs: Any, live: Live, tmp_path: Path
) -> None:
    """Rotate and scale handles: a drag of the round handle turns the image about its pivot
    (the image's centre), one of the square handle scales it; the stored fit changed by the
    angle and factor the pointer asked for, and the image is drawn there. The keys [ ] , .
    do the same in steps, and quick presses are stored one after the other."""
    import cv2
    import numpy as np

    img = np.full((300, 400, 3), 255, np.uint8)
    cv2.rectangle(img, (50, 40), (120, 90), (0, 0, 255), -1)
    png = cv2.imencode(".png", img)[1].tobytes()
    # x = 0.02 u, y = 6 - 0.02 v: the image's centre (200, 150) px is at (4, 3) m.
    points = [{"pixel": [0, 0], "position": [0, 6]}, {"pixel": [400, 300], "position": [8, 0]}]
    base = "/v1/buildings/fpr/levels/0/floor-plan"
    with _admin(live) as admin:
        assert admin.post("/v1/buildings", json={"building_id": "fpr", "name": "Turn"}).is_success
        assert admin.post("/v1/buildings/fpr/levels", json={"ordinal": 0, "short_name": "G"})
        r = admin.put(f"{base}/image", content=png, headers={"Content-Type": "image/png"})
        assert r.status_code == 201, r.text
        r = admin.put(
            f"{base}/placement",
            json={"control_points": points},
            headers={"If-Match": r.headers["ETag"]},
        )
        assert r.status_code == 200, r.text
        fit0 = r.json()["fit"]

    def stored() -> dict:
        with _admin(live) as admin:
            return dict(admin.get(base).json()["fit"])

    tab = tabs()
    tab.sign_in(ADMIN_KEY)
    p = tab.page
    tab.open("#/b/fpr/level/0")
    p.wait_for_function(
        "() => document.querySelector('#level-plan').dataset.floorPlan === 'placed'"
    )
    p.click("#floor-drag")
    p.wait_for_function("() => !!document.querySelector('#level-plan').dataset.handles")
    hs = _handles(tab)
    scale = _view(tab, "#level-plan")[0]
    centre = _on_screen(tab, "#level-plan", 4.0, 3.0)
    assert np.allclose(hs["pivot"], centre, atol=0.2)

    # Turn: the round handle carried 30° counter-clockwise (in the building) round the pivot.
    turn = np.radians(30)
    px, py = hs["pivot"]
    dx, dy = hs["rotate"][0] - px, hs["rotate"][1] - py
    path = []
    for k in range(1, 11):
        a = turn * k / 10  # screen y runs down: a counter-clockwise turn in the building
        path.append((px + dx * np.cos(a) + dy * np.sin(a), py - dx * np.sin(a) + dy * np.cos(a)))
    answer = _drag(tab, hs["rotate"], path)
    sent = json.loads(answer.request.post_data or "{}")["control_points"]
    assert [c["pixel"] for c in sent] == [c["pixel"] for c in points]
    fit = stored()
    assert fit["rotation_deg"] - fit0["rotation_deg"] == pytest.approx(30, abs=1.0)
    assert fit["scale_m_per_px"][0] == pytest.approx(fit0["scale_m_per_px"][0], rel=0.01)
    m = np.array(fit["matrix"])
    # The pivot stays where it was; the red room (pixel 85, 65) turned about it is drawn red.
    assert np.allclose(m @ [200, 150, 1], [4, 3], atol=1e-3)
    red = m @ [85, 65, 1]
    c, s = np.cos(turn), np.sin(turn)
    expected = np.array([4, 3]) + np.array([[c, -s], [s, c]]) @ (np.array([1.7, 4.7]) - [4, 3])
    assert np.allclose(red, expected, atol=0.05), (red, expected)
    p.wait_for_timeout(100)
    rgb = _pixel(tab, "#level-plan", *_on_screen(tab, "#level-plan", *red))
    assert rgb[0] > 230 and rgb[1] < 110 and rgb[2] < 110, rgb
    tab.shot("level-floor-plan-turned-desktop")

    # Scale: the square handle (the image's corner) taken 1.5 times as far from the pivot
    # (zoomed out first, so the scaled image stays on screen).
    p.focus("#level-plan")
    p.keyboard.press("-")
    p.keyboard.press("-")
    p.wait_for_timeout(100)
    hs = _handles(tab)
    px, py = hs["pivot"]
    sx, sy = hs["scale"]
    path = [
        (px + (sx - px) * (1 + 0.05 * k), py + (sy - py) * (1 + 0.05 * k)) for k in range(1, 11)
    ]
    _drag(tab, hs["scale"], path)
    fit2 = stored()
    assert fit2["scale_m_per_px"][0] / fit["scale_m_per_px"][0] == pytest.approx(1.5, rel=0.02)
    assert fit2["rotation_deg"] == pytest.approx(fit["rotation_deg"], abs=0.2)
    m2 = np.array(fit2["matrix"])
    assert np.allclose(m2 @ [200, 150, 1], [4, 3], atol=1e-3)
    red2 = m2 @ [85, 65, 1]
    assert np.allclose(red2, np.array([4, 3]) + 1.5 * (red - [4, 3]), atol=0.08)
    p.wait_for_timeout(100)
    rgb = _pixel(tab, "#level-plan", *_on_screen(tab, "#level-plan", *red2))
    assert rgb[0] > 230 and rgb[1] < 110 and rgb[2] < 110, rgb
    tab.shot("level-floor-plan-scaled-desktop")
    assert "×1.5" in p.inner_text("#floor-message"), p.inner_text("#floor-message")

    # The keyboard: three quick ] presses (1° clockwise each) and one . (1 % larger), stored
    # one PUT at a time, each with the previous answer's ETag (none refused).
    p.focus("#level-plan")
    for key in ["]", "]", "]", "."]:
        p.keyboard.press(key)
    p.wait_for_function(
        """(want) => {
          const s = document.querySelector('#floor-summary').textContent;
          const m = s.match(/turned (-?[0-9.]+)°/);
          return m && Math.abs(Number(m[1]) - want) < 0.06;
        }""",
        arg=fit2["rotation_deg"] - 3,
    )
    fit3 = stored()
    assert fit3["rotation_deg"] == pytest.approx(fit2["rotation_deg"] - 3, abs=0.01)
    assert fit3["scale_m_per_px"][0] / fit2["scale_m_per_px"][0] == pytest.approx(1.01, rel=1e-3)
    # The panel's buttons do the same for a pointer or a screen reader.
    with p.expect_response("**/floor-plan/placement"):
        p.get_by_role("button", name="Turn the image 1 degree counter-clockwise").click()
    p.locator("#floor-message").get_by_text("placement stored").wait_for()
    assert stored()["rotation_deg"] == pytest.approx(fit3["rotation_deg"] + 1, abs=0.01)

    # The pivot is a handle too: moved to the image's top-left corner, a turn keeps that
    # corner in place.
    corner = np.array(stored()["matrix"]) @ [0, 0, 1]
    p.focus("#level-plan")
    p.keyboard.press("0")  # fit: the whole image in view
    p.wait_for_timeout(100)
    hs = _handles(tab)
    target = _on_screen(tab, "#level-plan", *corner)
    box = p.locator("#level-plan").bounding_box()
    assert box is not None
    p.mouse.move(box["x"] + hs["pivot"][0], box["y"] + hs["pivot"][1])
    p.mouse.down()
    for k in range(1, 6):
        t = k / 5
        p.mouse.move(
            box["x"] + hs["pivot"][0] + t * (target[0] - hs["pivot"][0]),
            box["y"] + hs["pivot"][1] + t * (target[1] - hs["pivot"][1]),
        )
    p.mouse.up()
    p.focus("#level-plan")
    with p.expect_response("**/floor-plan/placement"):
        p.keyboard.press("[")
    p.locator("#floor-message").get_by_text("turned 1.0° counter-clockwise").wait_for()
    m5 = np.array(stored()["matrix"])
    assert np.allclose(m5 @ [0, 0, 1], corner, atol=2 / scale)
    tab.assert_clean()
