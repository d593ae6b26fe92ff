"""At or below capacity the frame endpoint answers every frame (issue 14).

Real HTTP through ``onelamp serve`` (one worker, default pools): bursts of as many
simultaneous ``POST /v1/locate/frame`` uploads as the worker's frame pool runs at once (the
size ``GET /v1/ping`` reports, as a batch client reads it), each burst starting the moment
the previous one was answered, and bursts of fewer. None may be refused with 503: a pool
that refuses work it has room for is not a bound but a loss.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path

import httpx
import pytest

from client import OneLampClient
from client.evaluate.setup import setup_scenario
from client.sim.dataset import load_dataset, simulate
from tests.reliability.live import ADMIN_KEY, live_server

pytestmark = pytest.mark.slow

ROUNDS = 4


def _burst(url: str, key: str, uploads: list[tuple[bytes, str]]) -> list[int]:
    """All of ``uploads`` at once, one connection each; their statuses."""
    gate = threading.Barrier(len(uploads))
    statuses: list[int] = []

    def send(image: bytes, meta: str) -> None:
        with httpx.Client(base_url=url, timeout=120) as c:
            request = c.build_request(
                "POST",
                "/v1/locate/frame",
                content=image,
                headers={"X-API-Key": key, "Content-Type": "image/jpeg", "X-Frame-Meta": meta},
            )
            gate.wait(timeout=60)
            statuses.append(c.send(request).status_code)

    threads = [threading.Thread(target=send, args=u) for u in uploads]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=180)
    return statuses


def test_bursts_of_the_frame_pool_size_get_no_503(tmp_path: Path) -> None:
    frames_dir = tmp_path / "frames"
    simulate("cheng2024", frames_dir, seed=3, limit=4)
    dataset = load_dataset(frames_dir)
    uploads = [
        (f.path.read_bytes(), json.dumps({**f.meta_body(), "algorithm": "auto"}))
        for f in dataset.frames
        if f.path is not None
    ]
    with live_server(tmp_path / "server") as live:
        with OneLampClient(live.url, ADMIN_KEY) as admin:
            setup_scenario(admin, dataset.scenario)
        ping = httpx.get(f"{live.url}/v1/ping", headers={"X-API-Key": live.locate_key})
        pool = int(ping.json()["cpu_pools"]["frame"])
        assert pool >= 1
        # Every frame is located alone first: the bursts below test capacity, not the frames.
        for image, meta in uploads:
            r = httpx.post(
                f"{live.url}/v1/locate/frame",
                content=image,
                headers={
                    "X-API-Key": live.locate_key,
                    "Content-Type": "image/jpeg",
                    "X-Frame-Meta": meta,
                },
                timeout=120,
            )
            assert r.status_code == 200, r.text
        seen: list[int] = []
        for size in [pool] * ROUNDS + list(range(1, pool)):
            batch = [uploads[(len(seen) + i) % len(uploads)] for i in range(size)]
            statuses = _burst(live.url, live.locate_key, batch)
            assert len(statuses) == size
            seen += statuses
        assert seen == [200] * len(seen), seen
