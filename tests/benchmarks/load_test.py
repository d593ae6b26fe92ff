"""Load test of the feature path over real HTTP: throughput, latency, overload, recovery.

A script, not a test (docs/simulator.md#benchmark-protocols): it starts its own server, drives it, prints a
report and stops everything by itself; every loop is bounded in count and time, and all
traffic goes to 127.0.0.1.

    .venv/bin/python tests/benchmarks/load_test.py                 # ~3 minutes
    .venv/bin/python tests/benchmarks/load_test.py --workers 4 --duration 20 \\
        --database-url postgresql+psycopg://postgres@127.0.0.1:5432/test

What it does, all in one run against one server:

1. Starts ``python -m server serve --workers N`` (default 2) on a free loopback port, on a
   fresh SQLite database (or ``--database-url``), with the demo building seeded, and creates a
   ``locate`` key. The per-key rate limit is raised above what one machine can serve
   (``--rate``) so the capacity phases measure the service, not the limiter.
2. Runs the load generator in a **separate process** (an asyncio loop over
   ``httpx.AsyncClient``, bounded in-flight requests) against:
   - the feature path: ``POST /v1/locate`` with the README's demo request (``algorithm``
     ``auto``, a beacon, an ellipse and RSS: every algorithm's inputs present);
   - the trivial endpoint ``GET /v1/ping``: the same app, server and settings, and the same
     authentication (one key lookup), scope check and rate limit as locate, but no work.
     This is the fair baseline: an endpoint without the key check would compare locate
     against a bare HTTP round trip.
   Closed loop with ``--concurrency`` requests in flight, alternating feature/ping
   ``--pairs`` times (3) for ``--duration`` seconds each, on fresh connections every 2 s (so
   that the kernel's deal of connections to workers averages out). Reports requests/s and
   p50/p95/p99 latency, the ratio feature/ping of each pair and their median (target
   >= 70 %).
3. Overload: an open loop offering **twice** the measured feature capacity for
   ``--duration`` seconds. Every answer must be 200, 429 or 503 (with ``Retry-After``); it
   reports the mix, p50/p99 of the accepted (200) requests and their throughput.
4. Recovery: drops the offered load to half the capacity and reports, per second, the share
   of requests answered 200 — the service should be back to 100 % in the first second.
5. The frame path: renders ``--frames`` (4) frames of ``--frame-scenario`` (``chen2024``,
   13 MP JPEGs, seed ``--seed``) with the simulator, sets up that scenario's building, lamps,
   camera and calibration through the API (as ``onelamp eval --setup`` does), and runs a
   closed loop of ``POST /v1/locate/frame`` uploads, workers x 2 in flight (the frame pool),
   reporting frames/s, p50/p95/p99 and the server's CPU per frame: first multipart, then the
   frame as the whole body (``frame path (body)``, docs/api.md#frame-uploads).

Server CPU per request (all worker processes, from ``/proc``) is printed for every phase next
to the throughput: with the generator on the same cores it is the steadier of the two ratios.

The load generator shares the machine with the server: on a small machine its own CPU use
caps what it can offer, most visibly for the cheap ping (so the ratio is, if anything,
flattering the trivial endpoint less than a separate load machine would). Absolute numbers
depend on the machine; the ratios are the result.
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import json
import math
import multiprocessing as mp
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

import httpx

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from tests.benchmarks.readiness import READY_TIMEOUT_S, wait_ready  # noqa: E402

ADMIN = "load-test-admin-key-0123456789abcdef"

# The README's demo request (the demo building's ITF lamp seen by a level phone).
LOCATE_BODY: dict[str, Any] = {
    "building_id": "demo",
    "camera_id": "demo-phone",
    "observations": [
        {
            "signal": {"scheme": "itf", "code": "47"},
            "center_px": [2615.15, 1916.6],
            "beacon_px": [2766.92, 1916.6],
            "rss": 4.18e-6,
            "ellipse": {"center_px": [2615.15, 1916.6], "major_px": 249.97, "minor_px": 249.97},
        }
    ],
    "orientation": {"euler_deg": {"yaw": 0, "pitch": 0, "roll": 0}},
    "algorithm": "auto",
}
# Encoded once: the generator shares the server's cores, so its per-request work is kept to
# what a ping costs it too (a phone's JSON encoding is not the server's throughput).
LOCATE_BYTES = json.dumps(LOCATE_BODY).encode()


# ----------------------------------------------------------------------------- server


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start_server(args: argparse.Namespace, workdir: Path) -> tuple[subprocess.Popen, str]:
    port = _free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith(("ONELAMP_", "PROMETHEUS_"))}
    env.update(
        {
            "ONELAMP_ADMIN_KEY": ADMIN,
            "ONELAMP_DATA_DIR": str(workdir),
            "ONELAMP_RATE_LOCATE_PER_S": str(args.rate),
            "ONELAMP_RATE_LOCATE_BURST": str(int(args.rate)),
            # Every simulated phone connects from this one address.
            "ONELAMP_RATE_PER_CLIENT_PER_S": str(args.rate),
            "ONELAMP_RATE_PER_CLIENT_BURST": str(int(args.rate)),
            "ONELAMP_LOG_LEVEL": "warning",
        }
    )
    if args.database_url:
        env["ONELAMP_DATABASE_URL"] = args.database_url
    if args.cpu_pool is not None:
        env["ONELAMP_CPU_CONCURRENCY"] = json.dumps({"locate": args.cpu_pool})
    if args.queue_wait is not None:
        env["ONELAMP_CPU_QUEUE_WAIT_S"] = str(args.queue_wait)
    log = (workdir / "server.log").open("w")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "server",
            "serve",
            "--port",
            str(port),
            "--workers",
            str(args.workers),
        ],
        cwd=ROOT,
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    base = f"http://127.0.0.1:{port}"
    wait_ready(proc, base, timeout_s=args.ready_timeout, log=workdir / "server.log")
    return proc, base


def prepare_frames(base: str, workdir: Path, scenario: str, seed: int, n: int) -> Path:
    """Render ``n`` frames of ``scenario`` with the simulator, set up its building through the
    API (as ``onelamp eval --setup`` does) and write the uploads' manifest; returns its path."""
    from client import OneLampClient
    from client.evaluate.setup import setup_scenario
    from client.sim.dataset import load_dataset, simulate

    out = workdir / f"{scenario}-frames"
    simulate(scenario, out, seed, limit=n)
    dataset = load_dataset(out)
    with OneLampClient(base, ADMIN) as admin:
        setup_scenario(admin, dataset.scenario)
    manifest = [
        {"image": str(f.path), "meta": {**f.meta_body(), "algorithm": "auto", "mode": "best"}}
        for f in dataset.frames
        if f.path is not None
    ]
    path = workdir / "frames.json"
    path.write_text(json.dumps(manifest))
    return path


# ----------------------------------------------------------------------------- generator


def _percentiles(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"p50": None, "p95": None, "p99": None, "max": None}
    s = sorted(values)

    def q(p: float) -> float:
        return s[min(len(s) - 1, max(0, math.ceil(p * len(s)) - 1))] * 1e3

    return {"p50": q(0.50), "p95": q(0.95), "p99": q(0.99), "max": s[-1] * 1e3}


# The frame path's uploads, (image bytes, meta JSON), read by the generator process from the
# manifest prepare_frames wrote; requests take them in turn.
_FRAMES: list[tuple[bytes, str]] = []
_frame_turn = itertools.count()


def _load_frames(manifest: Path) -> None:
    entries = json.loads(manifest.read_text())
    _FRAMES[:] = [(Path(e["image"]).read_bytes(), json.dumps(e["meta"])) for e in entries]


async def _send(client: httpx.AsyncClient, kind: str, key: str) -> tuple[int, float, bool]:
    started = time.perf_counter()
    try:
        if kind == "frame-body":
            image, meta = _FRAMES[next(_frame_turn) % len(_FRAMES)]
            r = await client.post(
                "/v1/locate/frame",
                content=image,
                headers={"X-API-Key": key, "Content-Type": "image/jpeg", "X-Frame-Meta": meta},
            )
        elif kind == "frame":
            image, meta = _FRAMES[next(_frame_turn) % len(_FRAMES)]
            r = await client.post(
                "/v1/locate/frame",
                files={"image": ("frame.jpg", image, "image/jpeg")},
                data={"meta": meta},
                headers={"X-API-Key": key},
            )
        elif kind == "locate":
            r = await client.post(
                "/v1/locate",
                content=LOCATE_BYTES,
                headers={"X-API-Key": key, "Content-Type": "application/json"},
            )
        else:
            path = "/healthz" if kind == "healthz" else "/v1/ping"
            r = await client.get(path, headers={"X-API-Key": key})
        retry_after = "retry-after" in r.headers
        return r.status_code, time.perf_counter() - started, retry_after
    except httpx.TimeoutException:
        return -1, time.perf_counter() - started, False
    except httpx.TransportError:
        return -2, time.perf_counter() - started, False


async def closed_loop(
    base: str, key: str, kind: str, concurrency: int, duration: float, round_s: float = 2.0
) -> dict:
    """``concurrency`` requests in flight for ``duration`` seconds, in rounds of ``round_s``
    seconds, each on fresh connections: uvicorn's workers share one listening socket, and the
    kernel may give one worker most of a burst of new connections, which then stay pinned to
    it for as long as they are kept alive (one worker busy, the other idle). Fresh rounds
    re-deal them, so a phase is not decided by one unlucky deal."""
    limits = httpx.Limits(
        max_connections=concurrency, max_keepalive_connections=concurrency, keepalive_expiry=2.0
    )
    results: list[tuple[int, float, bool]] = []
    started = time.perf_counter()
    end = started + duration
    while time.perf_counter() < end:
        deadline = min(end, time.perf_counter() + round_s)
        async with httpx.AsyncClient(base_url=base, limits=limits, timeout=30) as client:

            async def worker(client: httpx.AsyncClient = client, until: float = deadline) -> None:
                while time.perf_counter() < until:
                    results.append(await _send(client, kind, key))

            await asyncio.gather(*(worker() for _ in range(concurrency)))
    elapsed = time.perf_counter() - started
    ok = [lat for status, lat, _ in results if status == 200]
    return {
        "kind": kind,
        "mode": "closed",
        "concurrency": concurrency,
        "requests": len(results),
        "ok_per_s": len(ok) / elapsed,
        "statuses": dict(Counter(status for status, _, _ in results)),
        "latency_ms": _percentiles(ok),
    }


async def open_loop(
    base: str, key: str, kind: str, rate: float, duration: float, max_in_flight: int
) -> dict:
    """Offer ``rate`` requests/s regardless of answers (what overload looks like).

    Connections are spread over several small clients: one pool of hundreds of connections
    costs the generator more CPU per request than the server spends answering it."""
    per_client = 32
    n_clients = max(1, math.ceil(max_in_flight / per_client))
    limits = httpx.Limits(
        max_connections=per_client, max_keepalive_connections=per_client, keepalive_expiry=2.0
    )
    clients = [
        httpx.AsyncClient(base_url=base, limits=limits, timeout=30) for _ in range(n_clients)
    ]
    results: list[tuple[float, int, float, bool]] = []
    dropped = 0
    in_flight = 0
    try:
        tasks: set[asyncio.Task] = set()
        t0 = time.perf_counter()
        n = int(rate * duration)

        async def one(client: httpx.AsyncClient, sent_at: float) -> None:
            nonlocal in_flight
            in_flight += 1
            try:
                status, lat, ra = await _send(client, kind, key)
                results.append((sent_at - t0, status, lat, ra))
            finally:
                in_flight -= 1

        for i in range(n):
            target = t0 + i / rate
            delay = target - time.perf_counter()
            if delay > 0:
                await asyncio.sleep(delay)
            if in_flight >= max_in_flight:
                dropped += 1  # the generator's own bound: never an unbounded backlog
                continue
            task = asyncio.create_task(one(clients[i % n_clients], time.perf_counter()))
            tasks.add(task)
            task.add_done_callback(tasks.discard)
        offered_s = time.perf_counter() - t0
        if tasks:
            await asyncio.wait(tasks, timeout=60)
    finally:
        for client in clients:
            await client.aclose()
    ok = [lat for _, status, lat, _ in results if status == 200]
    per_second: dict[int, Counter] = {}
    for at, status, _, _ in results:
        per_second.setdefault(int(at), Counter())[status] += 1
    refused = [(s, ra) for _, s, _, ra in results if s in (429, 503)]
    return {
        "kind": kind,
        "mode": "open",
        "offered_per_s": rate,
        "sent": len(results),
        "generator_dropped": dropped,
        "ok_per_s": len(ok) / offered_s,
        "statuses": dict(Counter(status for _, status, _, _ in results)),
        "refusals_with_retry_after": sum(1 for _, ra in refused if ra),
        "refusals": len(refused),
        "latency_ms": _percentiles(ok),
        "ok_share_per_second": {
            sec: round(c[200] / max(1, sum(c.values())), 3) for sec, c in sorted(per_second.items())
        },
    }


def _descendants(pid: int) -> list[int]:
    """``pid`` and every process below it (uvicorn's workers), from /proc."""
    found, stack = [], [pid]
    while stack:
        p = stack.pop()
        found.append(p)
        for task in Path(f"/proc/{p}/task").glob("*/children"):
            try:
                stack += [int(c) for c in task.read_text().split()]
            except OSError:
                continue
    return found


def server_cpu_s(pid: int) -> float | None:
    """CPU seconds (user + system) used so far by the server's processes; None off Linux."""
    tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
    if not Path(f"/proc/{pid}/stat").exists():
        return None
    total = 0.0
    for p in _descendants(pid):
        try:
            fields = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue  # exited meanwhile
        total += (int(fields[11]) + int(fields[12])) / tick  # utime, stime
    return total


def _generator(plan: list[dict], base: str, key: str, server_pid: int, out: mp.Queue) -> None:
    for step in plan:
        if step.get("frames"):
            _load_frames(Path(step["frames"]))

    async def run() -> list[dict]:
        results = []
        for step in plan:
            cpu_before = server_cpu_s(server_pid)
            if step["mode"] == "closed":
                res = await closed_loop(
                    base, key, step["kind"], step["concurrency"], step["duration"]
                )
            else:
                rate = float(step["rate"])
                res = await open_loop(
                    base, key, step["kind"], rate, step["duration"], step["max_in_flight"]
                )
            res["name"] = step["name"]
            cpu_after = server_cpu_s(server_pid)
            sent = res.get("requests", res.get("sent", 0))
            if cpu_before is not None and cpu_after is not None and sent:
                # Every request the phase sent, whatever its answer, spent this CPU.
                res["server_cpu_ms_per_request"] = (cpu_after - cpu_before) / sent * 1e3
            results.append(res)
        return results

    out.put(asyncio.run(run()))


def run_plan(plan: list[dict], base: str, key: str, server_pid: int) -> list[dict]:
    ctx = mp.get_context("spawn")
    out: mp.Queue = ctx.Queue()
    proc = ctx.Process(target=_generator, args=(plan, base, key, server_pid, out))
    proc.start()
    results: list[dict] = out.get(timeout=sum(s["duration"] for s in plan) + 300)
    proc.join(timeout=30)
    return results


# ----------------------------------------------------------------------------- report


def server_buckets(metrics_text: str, route: str, status_class: str = "2xx") -> dict[float, float]:
    """Cumulative bucket counts of one route's latency histogram, summed over workers."""
    out: dict[float, float] = {}
    for line in metrics_text.splitlines():
        if not line.startswith("onelamp_http_request_duration_seconds_bucket{"):
            continue
        if f'route="{route}"' not in line or f'status_class="{status_class}"' not in line:
            continue
        le = line.split('le="', 1)[1].split('"', 1)[0]
        bound = math.inf if le == "+Inf" else float(le)
        out[bound] = out.get(bound, 0.0) + float(line.rsplit(" ", 1)[1])
    return out


def bucket_quantile(
    before: dict[float, float], after: dict[float, float], q: float
) -> float | None:
    """Upper bound (ms) of the bucket holding quantile ``q`` of the samples between snapshots."""
    delta = {b: after.get(b, 0.0) - before.get(b, 0.0) for b in after}
    total = delta.get(math.inf, 0.0)
    if total <= 0:
        return None
    for bound in sorted(delta):
        if delta[bound] >= q * total:
            return bound * 1e3
    return None


def server_side_means(metrics_text: str) -> dict[str, float]:
    """Mean server time (ms) per route over all its answers, from the
    ``onelamp_http_request_duration_seconds`` histogram every worker wrote."""
    sums: dict[str, float] = {}
    counts: dict[str, float] = {}
    for line in metrics_text.splitlines():
        for suffix, into in (("_sum", sums), ("_count", counts)):
            name = "onelamp_http_request_duration_seconds" + suffix + "{"
            if line.startswith(name):
                route = line.split('route="', 1)[1].split('"', 1)[0]
                into[route] = into.get(route, 0.0) + float(line.rsplit(" ", 1)[1])
    return {r: sums[r] / counts[r] * 1e3 for r in sums if counts.get(r)}


def _fmt(x: float | None) -> str:
    return "-" if x is None else f"{x:8.1f}"


def report(results: list[dict], args: argparse.Namespace) -> dict:
    print(f"\nOneLamp load test: {args.workers} uvicorn workers, concurrency {args.concurrency}, "
          f"{args.duration:.0f} s per phase, {os.cpu_count()} cores shared with the generator\n")  # fmt: skip
    print(f"{'phase':<22}{'req/s ok':>10}{'p50 ms':>9}{'p95 ms':>9}{'p99 ms':>9}  statuses")
    for r in results:
        lat = r["latency_ms"]
        print(f"{r['name']:<22}{r['ok_per_s']:10.1f}{_fmt(lat['p50'])} {_fmt(lat['p95'])} "
              f"{_fmt(lat['p99'])}  {r['statuses']}")  # fmt: skip
    feat = [r for r in results if r["kind"] == "locate" and r["mode"] == "closed"]
    ping = [r for r in results if r["kind"] == "ping" and r["mode"] == "closed"]
    feat_rps = statistics.mean(r["ok_per_s"] for r in feat)
    ping_rps = statistics.mean(r["ok_per_s"] for r in ping)
    # Each feature phase against the ping phase right after it: drift cancels within a pair.
    pair_ratios = [f["ok_per_s"] / p["ok_per_s"] for f, p in zip(feat, ping, strict=True)]
    ratio = statistics.median(pair_ratios)
    over = next(r for r in results if r["name"] == "overload 2x")
    rec = next(r for r in results if r["name"] == "recovery 0.5x")
    unexpected = {s: n for s, n in over["statuses"].items() if s not in (200, 429, 503)}
    first_second = rec["ok_share_per_second"].get(0)
    print(f"\nfeature path  {feat_rps:8.1f} req/s   trivial endpoint (/v1/ping, same auth) "
          f"{ping_rps:8.1f} req/s   (means over {len(feat)} pairs of phases)")  # fmt: skip
    print(f"ratio feature/ping per pair {', '.join(f'{x:.1%}' for x in pair_ratios)}; "
          f"median {ratio:.1%} (target >= 70 %)")  # fmt: skip
    cpu_feat = [r.get("server_cpu_ms_per_request") for r in feat]
    cpu_ping = [r.get("server_cpu_ms_per_request") for r in ping]
    cpu_ratio = None
    if None not in cpu_feat + cpu_ping:
        cpu_ratio = statistics.median(p / f for f, p in zip(cpu_feat, cpu_ping, strict=True))  # type: ignore[operator]
        print(f"server CPU per request (all workers, /proc): feature "
              f"{', '.join(f'{x:.2f}' for x in cpu_feat)} ms, ping "
              f"{', '.join(f'{x:.2f}' for x in cpu_ping)} ms; ping/feature median "
              f"{cpu_ratio:.1%} (about the ratio a generator on its own machine would see)")  # fmt: skip
    print(f"overload at 2x ({over['offered_per_s']:.0f} req/s offered): accepted "
          f"{over['ok_per_s']:.1f} req/s, p99 of accepted {_fmt(over['latency_ms']['p99']).strip()} ms, "
          f"refused {over['refusals']} (with Retry-After: {over['refusals_with_retry_after']}), "
          f"other statuses {unexpected or 'none'}")  # fmt: skip
    print(f"  the generator delivered {over['sent']} of {over['sent'] + over['generator_dropped']} "
          f"offered requests (it drops what would pass {512} in flight: its own bound)")  # fmt: skip
    srv = over.get("server_2xx_ms", {})
    print(f"  server-side time of the accepted requests during overload (histogram buckets): "
          f"p50 <= {srv.get('p50_le')} ms, p99 <= {srv.get('p99_le')} ms")  # fmt: skip
    print(f"recovery at 0.5x: share answered 200 per second {rec['ok_share_per_second']} "
          f"(first second {first_second})")  # fmt: skip
    frames = [r for r in results if r["name"].startswith("frame path")]
    frame = frames[0] if frames else None
    for frame_phase in frames:
        lat = frame_phase["latency_ms"]
        cpu = frame_phase.get("server_cpu_ms_per_request")
        print(f"{frame_phase['name']} ({args.frame_scenario} frames, {frame_phase['concurrency']} uploads in flight): "
              f"{frame_phase['ok_per_s']:.1f} frames/s, p50/p95/p99 {_fmt(lat['p50']).strip()} / "
              f"{_fmt(lat['p95']).strip()} / {_fmt(lat['p99']).strip()} ms, "
              f"server CPU {'-' if cpu is None else f'{cpu:.1f}'} ms per frame, "
              f"statuses {frame_phase['statuses']}")  # fmt: skip
    summary = {
        "feature_rps": feat_rps,
        "ping_rps": ping_rps,
        "ratio": ratio,
        "pair_ratios": pair_ratios,
        "server_cpu_ratio": cpu_ratio,
        "overload": over,
        "recovery": rec,
        "frame": frame,
        "phases": results,
        "ok": ratio >= 0.7 and not unexpected and (first_second or 0) >= 0.99,
    }
    return summary


def frame_phases(
    args: argparse.Namespace, base: str, key: str, server_pid: int, workdir: Path
) -> list[dict]:
    """The frame path at capacity: rendered JPEGs through ``POST /v1/locate/frame``."""
    manifest = prepare_frames(base, workdir, args.frame_scenario, args.seed, args.frames)
    entry = json.loads(manifest.read_text())[0]
    check = httpx.post(
        f"{base}/v1/locate/frame",
        files={"image": ("frame.jpg", Path(entry["image"]).read_bytes(), "image/jpeg")},
        data={"meta": json.dumps(entry["meta"])},
        headers={"X-API-Key": key},
        timeout=60,
    )
    check.raise_for_status()
    c = args.frame_concurrency or 2 * args.workers
    step = {"mode": "closed", "concurrency": c, "frames": str(manifest)}
    # Multipart as before, then the frame as the whole body (docs/api.md#frame-uploads).
    plan = [{**step, "kind": "frame", "name": "warm-up", "duration": 3.0}]
    for kind, name in (("frame", "frame path"), ("frame-body", "frame path (body)")):
        plan.append({**step, "kind": kind, "name": name, "duration": max(args.duration, 10.0)})
    return run_plan(plan, base, key, server_pid)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--concurrency",
        type=int,
        default=8,
        help="closed-loop requests in flight (workers x locate pool)",
    )
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument(
        "--pairs", type=int, default=3, help="alternating feature/ping capacity phase pairs"
    )
    parser.add_argument("--rate", type=float, default=100_000.0, help="per-key locate rate limit")
    parser.add_argument("--database-url", default=None)
    parser.add_argument("--cpu-pool", type=int, default=None, help="locate slots per worker")
    parser.add_argument("--queue-wait", type=float, default=None, help="seconds to wait for a slot")
    parser.add_argument(
        "--frame-scenario",
        default="chen2024",
        help="simulator scenario whose frames load the frame path (13 MP); 'none' skips it",
    )
    parser.add_argument("--frames", type=int, default=4, help="frames rendered for the frame path")
    parser.add_argument(
        "--frame-concurrency",
        type=int,
        default=None,
        help="frame uploads in flight (default: workers x the frame pool of 2)",
    )
    parser.add_argument("--seed", type=int, default=7, help="simulator seed of the frames")
    parser.add_argument(
        "--ready-timeout",
        type=float,
        default=READY_TIMEOUT_S,
        help="seconds to wait for the server's /readyz (a loaded machine starts it slowly)",
    )
    parser.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="onelamp-load-") as tmp:
        proc, base = start_server(args, Path(tmp))
        try:
            r = httpx.post(f"{base}/v1/keys", json={"name": "load", "scopes": ["locate"]},
                           headers={"X-API-Key": ADMIN})  # fmt: skip
            r.raise_for_status()
            key = r.json()["secret"]
            check = httpx.post(f"{base}/v1/locate", json=LOCATE_BODY, headers={"X-API-Key": key})
            check.raise_for_status()
            d, c = args.duration, args.concurrency
            closed = [
                {"name": "warm-up", "kind": "locate", "mode": "closed", "concurrency": c, "duration": 2.0}
            ]  # fmt: skip
            for i in range(1, args.pairs + 1):
                closed += [
                    {"name": f"feature ({i})", "kind": "locate", "mode": "closed", "concurrency": c, "duration": d},
                    {"name": f"ping ({i})", "kind": "ping", "mode": "closed", "concurrency": c, "duration": d},
                ]  # fmt: skip
            results = run_plan(closed, base, key, proc.pid)
            # Server-side time per answer in the capacity phases (warm-up included).
            server_ms = server_side_means(httpx.get(f"{base}/metrics").text)
            capacity = statistics.mean(
                r["ok_per_s"] for r in results if r["kind"] == "locate" and r["name"] != "warm-up"
            )
            overload = [
                {"name": "overload 2x", "kind": "locate", "mode": "open", "rate": 2 * capacity,
                 "duration": d, "max_in_flight": 512},
                {"name": "recovery 0.5x", "kind": "locate", "mode": "open", "rate": 0.5 * capacity,
                 "duration": max(5.0, d / 2), "max_in_flight": 512},
            ]  # fmt: skip
            before = server_buckets(httpx.get(f"{base}/metrics").text, "/v1/locate")
            results += run_plan(overload[:1], base, key, proc.pid)
            after = server_buckets(httpx.get(f"{base}/metrics").text, "/v1/locate")
            results += run_plan(overload[1:], base, key, proc.pid)
            results[-2]["server_2xx_ms"] = {
                "p50_le": bucket_quantile(before, after, 0.50),
                "p99_le": bucket_quantile(before, after, 0.99),
            }
            if args.frame_scenario != "none":
                results += frame_phases(args, base, key, proc.pid, Path(tmp))
            results = [r for r in results if r["name"] != "warm-up"]
        finally:
            proc.terminate()
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
    summary = report(results, args)
    summary["server_mean_ms"] = server_ms
    loc, png = server_ms.get("/v1/locate"), server_ms.get("/v1/ping")
    if loc and png:
        print(f"server-side mean wall time per answer in the capacity phases (from /metrics, "
              f"waiting for a slot included): locate {loc:.2f} ms, ping {png:.2f} ms")  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
