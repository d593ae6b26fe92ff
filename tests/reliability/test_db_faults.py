"""The database going away and coming back, on a PostgreSQL cluster the tests own.

While it is down: /readyz is 503; locate keeps answering from this worker's cache (lamp
snapshot, camera, key confirmed within ``db_outage_grace_s`` and after any revocation the
worker has read) flagged ``stale-lamp-db``, and otherwise gets 503 problems; admin writes get 503 and nothing is half-written. After it
restarts the same app recovers by itself (``pool_pre_ping``).
"""

from __future__ import annotations

import time
import uuid
from collections.abc import Iterator
from typing import Any

import pytest
from sqlalchemy import create_engine, event, text

from tests.api.bodies import assert_problem, lamp, make_lab
from tests.reliability.helpers import app_client, locate_body, migrate, new_key
from tests.reliability.pgcluster import PgCluster

pytestmark = [pytest.mark.postgres, pytest.mark.slow]


@pytest.fixture(scope="module")
def cluster() -> Iterator[PgCluster]:
    c = PgCluster()
    c.start()
    try:
        yield c
    finally:
        c.destroy()


@pytest.fixture
def db(cluster: PgCluster) -> str:
    if not cluster.running:
        cluster.start()
    name = f"t_{uuid.uuid4().hex[:10]}"
    engine = create_engine(cluster.url, isolation_level="AUTOCOMMIT")
    with engine.connect() as conn:
        conn.execute(text(f'CREATE DATABASE "{name}"'))
    engine.dispose()
    url = cluster.url_for(name)
    migrate(url)
    return url


def _wait_ready(c: Any, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while c.get("/readyz").status_code != 200:
        assert time.monotonic() < deadline, "the service did not recover"
        time.sleep(0.2)


def test_outage_serves_locate_from_cache_refuses_writes_and_recovers(
    cluster: PgCluster, db: str
) -> None:
    with app_client(db, db_outage_grace_s=30) as c:
        make_lab(c)
        c.post("/v1/buildings", json={"building_id": "cold", "name": "Cold"})
        _, phone = new_key(c, "locate")
        _, fresh = new_key(c, "locate", name="never-used")
        _, surveyor = new_key(c, "survey", name="surveyor")
        assert c.get("/v1/buildings", headers={"X-API-Key": surveyor}).status_code == 200
        h = {"X-API-Key": phone}
        warm = c.post("/v1/locate", json=locate_body(), headers=h)
        assert warm.status_code == 200, warm.text
        assert "stale-lamp-db" not in warm.json()["quality_flags"]

        cluster.stop()
        # Not ready, as a problem.
        r = c.get("/readyz")
        body = assert_problem(r, 503, "not-ready")
        assert body["database"] == "down"
        # Still live: the image's HEALTHCHECK (docker/Dockerfile) must not restart every
        # replica because the database is down.
        assert c.get("/healthz").status_code == 200
        # Locate: answered from the cache, flagged.
        r = c.post("/v1/locate", json=locate_body(), headers=h)
        assert r.status_code == 200, r.text
        assert "stale-lamp-db" in r.json()["quality_flags"]
        assert r.json()["position"] == warm.json()["position"]
        assert r.json()["lamp_db_version"] == warm.json()["lamp_db_version"]
        # A building this worker never cached, or a key it never confirmed: 503, not a guess.
        r = c.post("/v1/locate", json=locate_body(building_id="cold"), headers=h)
        assert_problem(r, 503, "service-unavailable")
        assert int(r.headers["Retry-After"]) >= 1
        assert_problem(c.post("/v1/locate", json=locate_body(), headers={"X-API-Key": fresh}), 503)
        # Writes and reads of the admin data: 503, with nothing written.
        assert_problem(c.post("/v1/buildings", json={"building_id": "b2", "name": "B"}), 503)
        assert_problem(
            c.patch(
                "/v1/buildings/lab/lamps/L-017",
                json={"optical_power_w": 99.0},
                headers={"If-Match": "*"},
            ),
            503,
        )
        assert_problem(c.post("/v1/buildings/lab/lamps:import", json=[lamp(lamp_id="L-9")]), 503)
        # A survey key this worker confirmed is still not served through the outage.
        assert_problem(c.get("/v1/buildings", headers={"X-API-Key": surveyor}), 503)
        metrics = c.get("/metrics").text
        assert "onelamp_stale_lamp_db_answers_total" in metrics

        cluster.start()
        _wait_ready(c)
        r = c.post("/v1/locate", json=locate_body(), headers=h)
        assert r.status_code == 200 and "stale-lamp-db" not in r.json()["quality_flags"]
        assert (
            c.post("/v1/locate", json=locate_body(), headers={"X-API-Key": fresh}).status_code
            == 200
        )
        assert c.get("/v1/buildings/b2").status_code == 404
        assert c.get("/v1/buildings/lab/lamps/L-9").status_code == 404
        assert c.get("/v1/buildings/lab/lamps/L-017").json()["optical_power_w"] == 20.0
        assert c.post("/v1/buildings", json={"building_id": "b2", "name": "B"}).status_code == 201


def test_a_revocation_a_worker_has_read_is_honoured_through_an_outage(
    cluster: PgCluster, db: str
) -> None:
    with app_client(db, db_outage_grace_s=30) as a, app_client(db, db_outage_grace_s=30) as b:
        make_lab(a)
        names = ("revoked", "idle", "unseen", "other")
        keys = {name: new_key(a, "locate", name=name) for name in names}
        heads = {name: {"X-API-Key": secret} for name, (_, secret) in keys.items()}

        def locate(name: str) -> Any:
            return b.post("/v1/locate", json=locate_body(), headers=heads[name])

        # Worker b confirms two keys; worker a revokes one of them, which b never sees again.
        assert [locate(n).status_code for n in ("revoked", "idle")] == [200, 200]
        assert a.delete(f"/v1/keys/{keys['revoked'][0]}").status_code == 204
        # b's next lookups (of other keys) read that a revocation has happened since.
        assert [locate(n).status_code for n in ("unseen", "other")] == [200, 200]
        # The residual window: a revocation after b's last lookup, just before the outage.
        assert a.delete(f"/v1/keys/{keys['unseen'][0]}").status_code == 204

        cluster.stop()
        try:
            # Confirmed before a revocation b has read: it may have been theirs, so 503.
            for name in ("revoked", "idle"):
                assert_problem(locate(name), 503, "service-unavailable")
            for name in ("other", "unseen"):
                r = locate(name)
                assert r.status_code == 200, (name, r.text)
                assert "stale-lamp-db" in r.json()["quality_flags"]
        finally:
            cluster.start()
        _wait_ready(b)
        assert [locate(n).status_code for n in names] == [401, 200, 401, 200]


def test_cache_is_served_only_for_a_bounded_time(cluster: PgCluster, db: str) -> None:
    with app_client(db, db_outage_grace_s=1.0) as c:
        make_lab(c)
        assert c.post("/v1/locate", json=locate_body()).status_code == 200
        cluster.stop()
        try:
            assert c.post("/v1/locate", json=locate_body()).status_code == 200
            time.sleep(1.3)
            assert_problem(c.post("/v1/locate", json=locate_body()), 503)
        finally:
            cluster.start()
        _wait_ready(c)
        assert c.post("/v1/locate", json=locate_body()).status_code == 200


def test_a_commit_that_fails_writes_nothing(cluster: PgCluster, db: str) -> None:
    with app_client(db) as c:
        make_lab(c, lamps=())
        engine = c.app.state.engine
        armed = {"on": True}

        def die_before_commit(conn: Any) -> None:
            # The database goes away after every row of the import was flushed, just before
            # the COMMIT reaches it.
            if armed["on"]:
                armed["on"] = False
                cluster.stop("immediate")

        event.listen(engine, "commit", die_before_commit)
        try:
            rows = [lamp(lamp_id=f"L-{i}") for i in range(20)]
            r = c.post("/v1/buildings/lab/lamps:import", json=rows)
            assert_problem(r, 503, "service-unavailable")
        finally:
            event.remove(engine, "commit", die_before_commit)
            if not cluster.running:
                cluster.start()
        _wait_ready(c)
        assert c.get("/v1/buildings/lab/lamps").json()["total"] == 0
        # And the same import now lands whole.
        r = c.post("/v1/buildings/lab/lamps:import", json=rows)
        assert r.status_code == 200, r.text
        assert c.get("/v1/buildings/lab/lamps").json()["total"] == 20


def _cluster_pids(cluster: PgCluster) -> list[int]:
    """The postmaster (first line of postmaster.pid) and every process it started."""
    import subprocess

    postmaster = int((cluster.data / "postmaster.pid").read_text().split()[0])
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(postmaster)], capture_output=True)
    return [postmaster, *(int(p) for p in out.stdout.split())]


def _timed(call: Any) -> tuple[Any, float]:
    started = time.monotonic()
    r = call()
    return r, time.monotonic() - started


@pytest.mark.timeout(120)  # a regression hangs; the finally below resumes the cluster
def test_a_hung_database_behaves_like_a_stopped_one(cluster: PgCluster, db: str) -> None:
    """SIGSTOP on the postmaster and its backends: TCP still connects and every packet is
    acknowledged, but nothing answers (a partition or a failover looks so)."""
    import os
    import signal
    from concurrent.futures import ThreadPoolExecutor

    with app_client(db, db_outage_grace_s=60) as c:
        make_lab(c)
        _, phone = new_key(c, "locate")
        h = {"X-API-Key": phone}
        assert c.post("/v1/locate", json=locate_body(), headers=h).status_code == 200
        assert c.get("/v1/buildings").status_code == 200
        pids = _cluster_pids(cluster)
        for pid in pids:
            os.kill(pid, signal.SIGSTOP)
        try:
            r, took = _timed(lambda: c.get("/readyz"))
            assert_problem(r, 503, "not-ready")
            assert took < 1.5, f"/readyz took {took:.1f} s"
            # Concurrent locates (pooled connections stuck mid-ping, new ones never answered):
            # each is answered from the cache within the bound.
            with ThreadPoolExecutor(8) as pool:
                runs = list(
                    pool.map(
                        lambda _: _timed(
                            lambda: c.post("/v1/locate", json=locate_body(), headers=h)
                        ),
                        range(16),
                    )
                )
            print(f"hung db: /readyz {took:.2f} s, locates max {max(t for _, t in runs):.2f} s")
            for r, took in runs:
                assert r.status_code == 200, r.text
                assert "stale-lamp-db" in r.json()["quality_flags"]
                assert took < 5.0, f"a locate waited {took:.1f} s"
            # Writes and admin reads: 503 within the bound, a while into the outage too.
            for call in (
                lambda: c.post("/v1/buildings", json={"building_id": "b2", "name": "B"}),
                lambda: c.get("/v1/buildings"),
            ):
                for _ in range(2):
                    r, took = _timed(call)
                    assert_problem(r, 503, "service-unavailable")
                    assert took < 5.0, f"{r.request.url} waited {took:.1f} s"
                    print(f"hung db: {r.request.method} {r.request.url.path} {took:.2f} s")
                    time.sleep(1.2)  # past the hold: the next one meets the timeout again
            r, took = _timed(lambda: c.get("/readyz"))
            assert r.status_code == 503 and took < 1.5, took
        finally:
            for pid in pids:
                os.kill(pid, signal.SIGCONT)
        resumed = time.monotonic()
        _wait_ready(c, timeout=10)
        deadline = resumed + 5
        while True:
            r = c.post("/v1/locate", json=locate_body(), headers=h)
            if r.status_code == 200 and "stale-lamp-db" not in r.json()["quality_flags"]:
                break
            assert time.monotonic() < deadline, "not recovered within 5 s of the resume"
            time.sleep(0.1)
        print(f"hung db: recovered {time.monotonic() - resumed:.2f} s after the resume")
        assert time.monotonic() - resumed < 5.0
        assert c.post("/v1/buildings", json={"building_id": "b2", "name": "B"}).status_code == 201


def test_the_service_engine_bounds_statements_and_keeps_the_url_options(postgres_url: str) -> None:
    from server.db.session import make_engine
    from server.settings import Settings

    engine = make_engine(postgres_url, Settings(db_statement_timeout_s=1.5))
    try:
        with engine.connect() as conn:
            assert conn.execute(text("SHOW statement_timeout")).scalar() == "1500ms"
            # The URL's own options (the tests' per-test schema) still apply.
            path = str(conn.execute(text("SHOW search_path")).scalar())
            assert path.strip('"') in postgres_url
    finally:
        engine.dispose()


def _lost(reason: str) -> float:
    from server.observability.metrics import FIX_LOG_LOST

    return float(FIX_LOG_LOST.labels(reason=reason)._value.get())


def _fix_rows(url: str) -> list[Any]:
    engine = create_engine(url)
    try:
        with engine.connect() as conn:
            return list(
                conn.execute(text("SELECT request_id, created_at, result FROM fix_log ORDER BY id"))
            )
    finally:
        engine.dispose()


def test_fixes_answered_during_an_outage_reach_the_fix_log_when_it_returns(
    cluster: PgCluster, db: str
) -> None:
    # Issue 13: fixes served from the cache while the database was down were never logged.
    with app_client(db, db_outage_grace_s=30, fix_log_backlog=2) as c:
        make_lab(c)
        r = c.put("/v1/buildings/lab/privacy", json={"fix_log_enabled": True})
        assert r.status_code == 200, r.text
        assert c.post("/v1/locate", json=locate_body()).status_code == 200
        lost_before = _lost("backlog-full")
        cluster.stop()
        during = []
        for _ in range(3):  # the backlog holds 2: the third is counted as lost
            r = c.post("/v1/locate", json=locate_body(), headers={"X-Device-ID": "out"})
            assert r.status_code == 200 and "stale-lamp-db" in r.json()["quality_flags"]
            during.append((r.json()["request_id"], time.time()))
        assert _lost("backlog-full") == lost_before + 1
        cluster.start()
        _wait_ready(c)
        after = c.post("/v1/locate", json=locate_body())
        assert after.status_code == 200 and "stale-lamp-db" not in after.json()["quality_flags"]
        rows = _fix_rows(db)
        ids = [row[0] for row in rows]
        assert ids[1:] == [during[0][0], during[1][0], after.json()["request_id"]]
        # Written late with the time they were answered, and marked as cached answers.
        for (_, answered), row in zip(during[:2], rows[1:3], strict=True):
            assert abs(row[1].timestamp() - answered) < 2
            assert "stale-lamp-db" in row[2]["quality_flags"]
        assert len(c.app.state.fix_backlog) == 0
