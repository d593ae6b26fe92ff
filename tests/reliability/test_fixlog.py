"""The opt-in fix log: per building, with retention; one device's history can be erased."""

from __future__ import annotations

import hashlib
import hmac
import stat
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import create_engine, text

from tests.api.bodies import assert_problem, make_lab
from tests.reliability.helpers import app_client, locate_body, migrate, new_key


@pytest.fixture(params=["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)])
def url(request: pytest.FixtureRequest) -> str:
    u: str = request.getfixturevalue("sqlite_url" if request.param == "sqlite" else "postgres_url")
    migrate(u)
    return u


DEVICE_KEY = "device-id-key-for-tests-0123456789abcdef"


def _keyed(key: str, device_id: str) -> str:
    return hmac.new(key.encode(), device_id.encode(), hashlib.sha256).hexdigest()


def _sql(url: str, query: str, **params: Any) -> list[Any]:
    engine = create_engine(url)
    try:
        with engine.begin() as conn:
            result = conn.execute(text(query), params)
            return list(result) if result.returns_rows else []
    finally:
        engine.dispose()


def test_nothing_is_logged_unless_the_building_opts_in(url: str) -> None:
    with app_client(url) as c:
        make_lab(c)
        r = c.get("/v1/buildings/lab/privacy")
        assert r.json() == {
            "building_id": "lab",
            "fix_log_enabled": False,
            "fix_log_retention_days": 30,
            "store_raw_frames": False,
        }
        assert r.headers["ETag"] == '"0"'
        assert (
            c.post("/v1/locate", json=locate_body(), headers={"X-Device-ID": "d1"}).status_code
            == 200
        )
        assert c.get("/v1/buildings/lab/fixes").json()["total"] == 0
        assert _sql(url, "SELECT count(*) FROM fix_log")[0][0] == 0


def test_fix_log_records_erases_a_device_and_applies_retention(url: str) -> None:
    key = {"device_id_key": DEVICE_KEY}
    with app_client(url, **key) as c, app_client(url, **key) as other_worker:
        make_lab(c)
        _, phone = new_key(c, "locate")
        ph = {"X-API-Key": phone}
        # The other worker has cached the building's policy (off) before the change.
        assert other_worker.post("/v1/locate", json=locate_body(), headers=ph).status_code == 200
        r = c.put(
            "/v1/buildings/lab/privacy",
            json={"fix_log_enabled": True, "fix_log_retention_days": 7},
            headers={"If-Match": '"0"'},
        )
        assert r.status_code == 200, r.text
        assert r.headers["ETag"] == '"1"'
        assert_problem(
            c.put(
                "/v1/buildings/lab/privacy",
                json={"fix_log_enabled": True},
                headers={"If-Match": '"0"'},
            ),
            412,
        )
        ids = []
        for device, worker in (("dev-1", c), ("dev-1", other_worker), ("dev-2", c)):
            r = worker.post("/v1/locate", json=locate_body(), headers={**ph, "X-Device-ID": device})
            assert r.status_code == 200, r.text
            ids.append(r.json()["request_id"])
        bad = locate_body()
        bad["observations"][0]["signal"] = {"scheme": "itf", "code": "98"}
        r = c.post("/v1/locate", json=bad, headers={**ph, "X-Device-ID": "dev-1"})
        assert_problem(r, 404, "unknown-lamp")
        assert_problem(
            c.post("/v1/locate", json=locate_body(), headers={"X-Device-ID": "not ok!"}), 422
        )

        page = c.get("/v1/buildings/lab/fixes").json()
        assert page["total"] == 4
        rows = {row["request_id"]: row for row in page["items"]}
        assert set(ids) <= set(rows)
        ok = rows[ids[0]]
        assert ok["outcome"] == "fix" and ok["algorithm"] == "ellipse-pinhole"
        assert (
            ok["inputs"]["observations"][0]["center_px"]
            == locate_body()["observations"][0]["center_px"]
        )
        assert ok["result"]["position"]["frame"] == "building:lab"
        assert ok["device_hash"] == _keyed(DEVICE_KEY, "dev-1")
        assert any(row["outcome"] == "unknown-lamp" for row in page["items"])
        assert "dev-1" not in str(_sql(url, "SELECT * FROM fix_log"))  # only the hash is kept
        assert c.get("/v1/buildings/lab/fixes", params={"device_id": "dev-1"}).json()["total"] == 3

        # Erase one device's history (a locate key may: the app offers "forget me").
        r = c.delete("/v1/devices/dev-1/fixes", headers=ph)
        assert r.status_code == 200 and r.json() == {
            "device_id": "dev-1",
            "deleted": 3,
            "tracks_deleted": 0,
        }
        assert c.get("/v1/buildings/lab/fixes").json()["total"] == 1
        assert c.delete("/v1/devices/dev-1/fixes", headers=ph).json()["deleted"] == 0

        # Retention: a row past it is never listed, and a new worker purges it on its next write.
        _sql(url, "UPDATE fix_log SET created_at = :t", t="2000-01-01T00:00:00+00:00")
        assert c.get("/v1/buildings/lab/fixes").json()["total"] == 0
    with app_client(url) as fresh:
        _, phone = new_key(fresh, "locate")
        assert (
            fresh.post("/v1/locate", json=locate_body(), headers={"X-API-Key": phone}).status_code
            == 200
        )
        assert _sql(url, "SELECT count(*) FROM fix_log")[0][0] == 1


def test_raw_frames_are_kept_only_when_the_building_asks_and_go_with_their_row(
    url: str,
) -> None:
    # Issue 13: store_raw_frames was accepted and did nothing.
    import json

    from tests.api.bodies import CAMERA
    from tests.reliability.test_frames_live import META
    from tests.vision.bombs import progressive_jpeg

    frame = progressive_jpeg(CAMERA["height"], CAMERA["width"])

    def post_frame(c: Any) -> str:
        r = c.post(
            "/v1/locate/frame",
            files={"image": ("f.jpg", frame, "image/jpeg")},
            data={"meta": json.dumps(META)},
            headers={"X-Device-ID": "cam-1"},
        )
        assert r.status_code == 422, r.text  # no lamp: logged like any outcome
        return str(r.json()["request_id"])

    with app_client(url) as c:
        _opt_in(c)
        plain = post_frame(c)
        (item,) = c.get("/v1/buildings/lab/fixes").json()["items"]
        assert item["request_id"] == plain and item["frame_stored"] is False
        assert_problem(c.get(f"/v1/buildings/lab/fixes/{plain}/frame"), 404, "not-found")
        r = c.put(
            "/v1/buildings/lab/privacy", json={"fix_log_enabled": True, "store_raw_frames": True}
        )
        assert r.status_code == 200 and r.json()["store_raw_frames"] is True
        kept = post_frame(c)
        items = {i["request_id"]: i for i in c.get("/v1/buildings/lab/fixes").json()["items"]}
        assert items[kept]["frame_stored"] is True and items[plain]["frame_stored"] is False
        r = c.get(f"/v1/buildings/lab/fixes/{kept}/frame")
        assert r.status_code == 200 and r.content == frame
        assert r.headers["content-type"] == "image/jpeg"
        assert_problem(c.get(f"/v1/buildings/nope/fixes/{kept}/frame"), 404)
        # Erasing the device erases its frames with its rows.
        assert c.delete("/v1/devices/cam-1/fixes").json()["deleted"] == 2
        assert _sql(url, "SELECT count(*) FROM fix_frames")[0][0] == 0
        assert_problem(c.get(f"/v1/buildings/lab/fixes/{kept}/frame"), 404)


def _opt_in(c: Any) -> None:
    make_lab(c)
    r = c.put("/v1/buildings/lab/privacy", json={"fix_log_enabled": True})
    assert r.status_code == 200, r.text


def _stored_hashes(url: str) -> list[str]:
    return [row[0] for row in _sql(url, "SELECT device_hash FROM fix_log ORDER BY id")]


def test_device_pseudonyms_are_keyed_and_old_plain_hashes_still_erased(url: str) -> None:
    # Issue 13: the plain SHA-256 of a predictable id ("phone-0001") is found by hashing
    # guesses; a keyed hash needs the server's key, which is kept out of the database.
    with app_client(url, device_id_key=DEVICE_KEY) as c:
        _opt_in(c)
        assert c.post("/v1/locate", json=locate_body(), headers={"X-Device-ID": "phone-0001"})
        (stored,) = _stored_hashes(url)
        assert stored == _keyed(DEVICE_KEY, "phone-0001")
        assert stored != hashlib.sha256(b"phone-0001").hexdigest()
        # A row written before pseudonyms were keyed is listed and erased with the new ones.
        _sql(
            url,
            "UPDATE fix_log SET device_hash = :h",
            h=hashlib.sha256(b"phone-0001").hexdigest(),
        )
        assert c.post("/v1/locate", json=locate_body(), headers={"X-Device-ID": "phone-0001"})
        page = c.get("/v1/buildings/lab/fixes", params={"device_id": "phone-0001"}).json()
        assert page["total"] == 2
        assert c.delete("/v1/devices/phone-0001/fixes").json()["deleted"] == 2
    with app_client(url, device_id_key="another-key-for-tests-0123456789abcdef") as c:
        assert c.post("/v1/locate", json=locate_body(), headers={"X-Device-ID": "phone-0001"})
        assert _stored_hashes(url) == [
            _keyed("another-key-for-tests-0123456789abcdef", "phone-0001")
        ]


def test_a_track_opened_before_pseudonyms_were_keyed_is_erased_with_its_device(
    url: str,
) -> None:
    # Issue 13: tracks were erased by the keyed pseudonym only, so one stored with the plain
    # SHA-256 (opened before the key) outlived its device's erasure; the fix log's rule now
    # holds for tracks too.
    from tests.api.bodies import CAMERA

    with app_client(url, device_id_key=DEVICE_KEY) as c:
        make_lab(c)
        body = {"building_id": "lab", "camera_id": CAMERA["camera_id"], "device_id": "phone-0001"}
        for _ in range(2):
            assert c.post("/v1/tracks", json=body).status_code == 201
        plain = hashlib.sha256(b"phone-0001").hexdigest()
        _sql(
            url,
            "UPDATE tracks SET device_hash = :h WHERE id = (SELECT min(id) FROM tracks)",
            h=plain,
        )
        hashes = sorted(row[0] for row in _sql(url, "SELECT device_hash FROM tracks"))
        assert hashes == sorted([plain, _keyed(DEVICE_KEY, "phone-0001")])
        r = c.delete("/v1/devices/phone-0001/fixes")
        assert r.status_code == 200 and r.json()["tracks_deleted"] == 2, r.text
        assert _sql(url, "SELECT count(*) FROM tracks")[0][0] == 0


def test_without_a_setting_the_device_key_is_generated_once_in_the_data_dir(
    url: str, tmp_path: Path
) -> None:
    data = tmp_path / "data"
    for _ in range(2):  # a restart keeps the key, so an erasure still finds the old rows
        with app_client(url, data_dir=data) as c:
            if not _stored_hashes(url):
                _opt_in(c)
            assert c.post("/v1/locate", json=locate_body(), headers={"X-Device-ID": "d"})
    path = data / "device-id-key"
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    key = path.read_text().strip()
    assert len(key) >= 32 and _stored_hashes(url) == [_keyed(key, "d")] * 2


def test_a_weak_device_key_is_refused_at_start_up(url: str) -> None:
    from server.device_key import WeakDeviceIdKey

    with (
        pytest.raises(WeakDeviceIdKey, match="ONELAMP_DEVICE_ID_KEY"),
        app_client(url, device_id_key="short"),
    ):
        pass


def test_serve_refuses_a_weak_device_key_with_one_line(tmp_path: Path) -> None:
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if not k.startswith("ONELAMP_")}
    env.update(ONELAMP_DATA_DIR=str(tmp_path), ONELAMP_DEVICE_ID_KEY="short")
    done = subprocess.run(
        [sys.executable, "-m", "server", "serve", "--no-demo"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    assert "ONELAMP_DEVICE_ID_KEY is too weak" in done.stderr and "Traceback" not in done.stderr


def _pending(n: int) -> Any:
    from server.db.base import utcnow
    from server.services.fixlog import PendingFix

    return PendingFix(
        building_id="lab",
        lamp_db_version="v1",
        request_id=f"r{n}",
        device_id=None,
        key_id=None,
        path="features",
        outcome="fix",
        algorithm=None,
        body={},
        result=None,
        created_at=utcnow(),
    )


def _lost(reason: str) -> float:
    from server.observability.metrics import FIX_LOG_LOST

    return float(FIX_LOG_LOST.labels(reason=reason)._value.get())


def test_the_outage_backlog_is_bounded_ordered_and_counts_what_it_loses() -> None:
    from server.services.fixlog import FixBacklog

    backlog = FixBacklog(capacity=3)
    full, failed, stopped = _lost("backlog-full"), _lost("write-failed"), _lost("shutdown")
    assert [backlog.hold(_pending(i)) for i in range(4)] == [True, True, True, False]
    assert _lost("backlog-full") == full + 1
    written: list[str] = []
    assert backlog.drain(lambda fix: written.append(fix.request_id)) == 3
    assert written == ["r0", "r1", "r2"] and len(backlog) == 0

    # A failing write (the database went again) keeps the fix, at the front, for next time;
    # one that keeps failing is dropped and counted, so it cannot block the others.
    backlog.hold(_pending(7))
    backlog.hold(_pending(8))

    def broken(fix: Any) -> None:
        raise OSError("down")

    for attempt in range(FixBacklog.MAX_FAILURES):
        with pytest.raises(OSError):
            backlog.drain(broken)
        assert len(backlog) == (2 if attempt < FixBacklog.MAX_FAILURES - 1 else 1)
    assert _lost("write-failed") == failed + 1
    assert backlog.abandon() == 1 and _lost("shutdown") == stopped + 1


_CRASHING_WORKER = """
import os, signal, sys
from pathlib import Path
from datetime import datetime
from server.services.fix_spool import FixSpool
from server.services.fixlog import FixBacklog, PendingFix, use_device_key
from server.settings import Settings

data, url = Path(sys.argv[1]), sys.argv[2]
use_device_key(Settings(data_dir=data, device_id_key=sys.argv[3]))
backlog = FixBacklog(10, FixSpool(data, url))
for n in range(3):
    backlog.hold(PendingFix(
        building_id="lab", lamp_db_version="v1", request_id=f"held-{n}", device_id="phone-7",
        key_id=None, path="features", outcome="no-fix", algorithm=None,
        body={"building_id": "lab"}, result=None,
        created_at=datetime.fromisoformat(sys.argv[4]),
    ))
written = []
backlog.DRAIN_PER_REQUEST = 1
backlog.drain(lambda fix: written.append(fix.request_id))  # held-0 reached the log
assert written == ["held-0"], written
os.kill(os.getpid(), signal.SIGKILL)  # a crash: no shutdown, no flush beyond the kernel's
"""


def _recovered() -> float:
    from server.observability.metrics import FIX_LOG_RECOVERED

    return float(FIX_LOG_RECOVERED._value.get())


def test_fixes_a_crashed_worker_held_are_written_by_the_next_worker(
    sqlite_url: str, tmp_path: Path
) -> None:
    # Issue 13: the outage backlog lived only in memory; a worker that crashed holding fixes
    # lost them uncounted. Its spool is taken over by the next worker of the database.
    import signal
    import subprocess
    import sys
    from datetime import UTC, datetime, timedelta

    migrate(sqlite_url)
    data = tmp_path / "data"
    answered = datetime.now(UTC).replace(microsecond=0) - timedelta(minutes=5)
    done = subprocess.run(
        [
            sys.executable,
            "-c",
            _CRASHING_WORKER,
            str(data),
            sqlite_url,
            DEVICE_KEY,
            answered.isoformat(),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == -signal.SIGKILL, done.stderr
    (spool,) = (data / "fix-backlog").iterdir()
    assert stat.S_IMODE(spool.stat().st_mode) == 0o600
    assert "phone-7" not in spool.read_text()  # the pseudonym only
    # Another database's worker leaves the spool alone.
    with app_client(f"sqlite:///{tmp_path / 'other.sqlite3'}", data_dir=data):
        pass
    migrate(f"sqlite:///{tmp_path / 'other.sqlite3'}")
    assert spool.exists()
    before = _recovered()
    with app_client(sqlite_url, data_dir=data, device_id_key=DEVICE_KEY) as c:
        assert _recovered() == before + 2 and len(c.app.state.fix_backlog) == 2
        assert not spool.exists()
        _opt_in(c)
        assert c.post("/v1/locate", json=locate_body()).status_code == 200
        rows = _sql(
            sqlite_url, "SELECT request_id, device_hash, created_at FROM fix_log ORDER BY id"
        )
        assert [r[0] for r in rows[:2]] == ["held-1", "held-2"] and len(rows) == 3
        assert rows[0][1] == _keyed(DEVICE_KEY, "phone-7")
        assert str(rows[0][2]).startswith(answered.strftime("%Y-%m-%d %H:%M:%S"))
        assert len(c.app.state.fix_backlog) == 0
    assert list((data / "fix-backlog").iterdir()) == []  # emptied, then removed at shutdown


def test_a_spool_line_cut_by_a_crash_is_counted_lost_and_a_live_spool_is_left_alone(
    tmp_path: Path,
) -> None:
    from server.services.fix_spool import FixSpool
    from server.services.fixlog import FixBacklog

    url = "sqlite:///x"
    live = FixBacklog(5, FixSpool(tmp_path, url))
    assert live.hold(_pending(1))
    other = FixBacklog(5, FixSpool(tmp_path, url))
    assert other.recover() == 0  # its worker holds the lock: not an orphan
    assert live.spool is not None
    path = live.spool.path
    live.spool.close(keep=True)  # the worker is gone, its file stays
    with path.open("a") as f:
        f.write('{"seq": 2, "fix": {"build')  # the line a crash cut short
    unreadable = _lost("spool-unreadable")
    assert other.recover() == 1 and _lost("spool-unreadable") == unreadable + 1
    # A clean shutdown leaves what it holds for the next start, not counted lost.
    stopped = _lost("shutdown")
    assert other.abandon() == 1 and _lost("shutdown") == stopped
    last = FixBacklog(5, FixSpool(tmp_path, url))
    assert last.recover() == 1
    written: list[str] = []
    assert last.drain(lambda fix: written.append(fix.request_id)) == 1 and written == ["r1"]
