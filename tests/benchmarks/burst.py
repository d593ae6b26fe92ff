"""A burst of simultaneous locates against one worker: how many become 200s, and how late.

A script, not a test: it starts its own one-worker server on loopback (fresh SQLite, the lab
building), opens ``--burst`` connections (500), sends one ``POST /v1/locate`` on each at once,
and prints the status mix, the latency of the 200s and the server's CPU. Bounded: one burst
per round, ``--rounds`` rounds (2), a 30 s client timeout.

    .venv/bin/python tests/benchmarks/burst.py
    .venv/bin/python tests/benchmarks/burst.py --set request_queue_wait_s=0 --set cpu_queue_wait_s=0.05

``--set name=value`` passes ONELAMP_ settings to the server (compare queue waits). 503s are
counted by the bound that refused them: the worker's requests in flight, or the locate pool.
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import json
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from tests.reliability.helpers import locate_body
from tests.reliability.live import live_server


async def burst(port: int, key: str, n: int) -> list[tuple[int, float]]:
    """``n`` connections, then one locate on each at once; raw HTTP/1.1 on asyncio streams,
    so the client's own CPU (on the same cores) stays small next to the server's."""
    raw = json.dumps(locate_body()).encode()
    request = (
        f"POST /v1/locate HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nX-API-Key: {key}\r\n"
        f"Content-Type: application/json\r\nContent-Length: {len(raw)}\r\n\r\n"
    ).encode() + raw
    conns = [await asyncio.open_connection("127.0.0.1", port) for _ in range(n)]
    gate = asyncio.Event()

    async def one(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> tuple[int, float]:
        await gate.wait()
        started = time.perf_counter()
        try:
            writer.write(request)
            async with asyncio.timeout(30):
                head = await reader.readuntil(b"\r\n\r\n")
                length = int(re.search(rb"(?i)content-length: *(\d+)", head)[1])  # type: ignore[index]
                payload = await reader.readexactly(length)
            status = int(head[9:12])
            if status == 503:  # which bound refused it: the worker's, or the locate pool's
                status = 5031 if b"in flight" in payload else 5032
        except (OSError, TimeoutError, asyncio.IncompleteReadError):
            status = 0
        finally:
            writer.close()
        return status, time.perf_counter() - started

    tasks = [asyncio.create_task(one(r, w)) for r, w in conns]
    await asyncio.sleep(0.5)
    gate.set()
    return await asyncio.gather(*tasks)


def report(results: list[tuple[int, float]], cpu_s: float) -> None:
    names = {5031: "503 requests", 5032: "503 locate pool", 0: "no answer"}
    mix = collections.Counter(names.get(s, str(s)) for s, _ in results)
    ok = sorted(t for s, t in results if s == 200)
    line = f"  statuses {dict(sorted(mix.items()))}; server CPU {cpu_s:.2f} s"
    if ok:
        q = statistics.quantiles(ok, n=20) if len(ok) > 1 else [ok[0]] * 19
        line += (
            f"; 200s: p50 {statistics.median(ok) * 1e3:.0f} ms, p95 {q[18] * 1e3:.0f} ms,"
            f" last {ok[-1] * 1e3:.0f} ms"
        )
    print(line, flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--burst", type=int, default=500)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    args = parser.parse_args()
    env: dict[str, Any] = {"rate_locate_per_s": 100_000, "rate_locate_burst": 100_000}
    # The burst comes from one address: its share of the key is unbounded too.
    env.update(rate_per_client_per_s=100_000, rate_per_client_burst=100_000)
    env.update(dict(item.split("=", 1) for item in args.set))
    with tempfile.TemporaryDirectory() as tmp, live_server(Path(tmp), **env) as live:
        print(f"burst of {args.burst} locates, one worker, settings {env}", flush=True)
        for _ in range(args.rounds):
            before = live.cpu_s()
            results = asyncio.run(burst(live.port, live.locate_key, args.burst))
            report(results, live.cpu_s() - before)
            time.sleep(1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
