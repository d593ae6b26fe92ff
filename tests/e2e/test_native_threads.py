"""The server's native thread pools are bounded (server/native.py): a frame request costs the
server process about one core for its wall time, not two.

Unbounded, OpenBLAS's worker thread spin-waits after the stripe decoder's least squares
(``ov.T @ ov`` in ``server/vision/stripes.py``), so a 12 MP corridor frame cost 2.5-3.5x its
wall time in CPU on a quiet machine. The server is started as users start it and its CPU is
read from ``/proc`` (all threads of the process). On a loaded machine wall time stretches,
which only lowers the ratio, so the bound cannot fail spuriously; it is meant to catch the
regression on a quiet one.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import httpx
import pytest

from tests.benchmarks.bench_endpoint import (
    ADMIN,
    process_cpu_s,
    rendered_uploads,
    server,
    thread_names,
)

pytestmark = [pytest.mark.e2e, pytest.mark.slow]

# One worker's request is sequential work (the event loop reads the upload, then one
# threadpool thread runs the route): CPU per wall second is ~1. Spinning pushed it to ~3.
MAX_CPU_PER_WALL = 1.4
REQUESTS = 6


@pytest.fixture(scope="module")
def frames(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("frames")  # rendered once, set up on each server


@pytest.mark.parametrize(
    ("uvicorn", "workers"),
    [(False, 1), (False, 2), (True, 2)],
    ids=["python -m server", "python -m server --workers 2", "uvicorn server.main:app --workers 2"],
)
def test_frame_request_costs_at_most_about_one_core(
    tmp_path: Path, frames: Path, uvicorn: bool, workers: int
) -> None:
    with (
        server(tmp_path, {}, workers=workers, uvicorn=uvicorn) as (pid, base),
        httpx.Client(base_url=base, headers={"X-API-Key": ADMIN}, timeout=120) as client,
    ):
        # The building scenario's first corridor frame (seed 7): the one whose ITF decode
        # ran a threaded BLAS product.
        (up,) = rendered_uploads(client, "building", frames, seed=7, n=1)
        meta = json.dumps(up.meta)

        def send() -> float:
            t0 = time.perf_counter()
            r = client.post(
                "/v1/locate/frame",
                files={"image": ("frame.jpg", up.data, "image/jpeg")},
                data={"meta": meta},
            )
            assert r.status_code == 200, r.text
            return time.perf_counter() - t0

        send()  # warm-up: imports, caches
        cpu0, wall = process_cpu_s(pid), 0.0
        for _ in range(REQUESTS):
            wall += send()
        cpu = process_cpu_s(pid) - cpu0
        threads = len(thread_names(pid))
    ratio = cpu / wall
    assert ratio <= MAX_CPU_PER_WALL, (
        f"server CPU {1e3 * cpu / REQUESTS:.0f} ms per request over {1e3 * wall / REQUESTS:.0f}"
        f" ms wall ({ratio:.2f} cores, {threads} threads): a native pool is not bounded"
    )
