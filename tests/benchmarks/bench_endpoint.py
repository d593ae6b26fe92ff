"""``POST /v1/locate/frame`` measured where the user pays for it (issue 14): not a test, a
script that starts its own server and prints ratios measured side by side in one run.

It starts ``python -m server serve`` (one uvicorn worker, SQLite, rate limits off) on a free
loopback port, sets the frame sets' buildings up through the API, and then, for every frame,
``--repeat`` times (after one warm-up), interleaved in this process:

* the floor: ``cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)`` of the same bytes (CPU from
  ``time.thread_time``, and wall clock);
* one upload at concurrency 1 over a kept-alive loopback connection: its wall latency as the
  client sees it, and the **server process's CPU** for it: every thread of the server's
  processes, ``/proc/<pid>/task/*/schedstat`` (nanoseconds) read before and after; a
  thread's spin-waiting counts, as it does for the next request on a busy core. The total
  from ``/proc/<pid>/stat`` (which also keeps exited threads' time) over the run is printed
  beside it as a check.

Frame sets (``--sets``):

* ``real``: the Luxapose 33 MP frames (``tests/realdata.py`` ``data_set("luxapose")``), the
  rig's building and camera registered as ``tests/frames`` do;
* ``chen2024``: rendered 13 MP single-lamp frames (ITF + beacon) of the simulator scenario;
* ``building``: rendered 12 MP frames of the ``building`` scenario as it draws them (mostly
  one lamp in view: an ITF corridor lamp or a PWM office lamp);
* ``multi``: rendered 12 MP frames of the ``building`` scenario's office floor from poses
  that see two or more PWM lamps whole (the multi-lamp solve);
* ``cheng2024``: rendered 2 MP single-lamp frames.

Rendered frames are kept in ``--data`` (default: a temporary folder) and reused by later runs
with the same folder, seed and count, so before/after runs see the same bytes.

Each frame is sent in each of ``--transports`` (default both, interleaved in every round):
``body``, the frame as the whole request body with its meta in ``X-Frame-Meta``, and
``multipart``, an ``image`` + ``meta`` form (docs/api.md#frame-uploads). Each is also sent once
per round with a meta the route refuses (422) once the body is read: the server CPU and wall
of the upload's reception and parsing alone.

Printed: per frame set, the medians of server CPU and wall per request, each divided by the
decode's (CPU by CPU, wall by wall; median over the set's frames of the per-frame ratios),
and the per-stage breakdown from the answer's ``timing_ms`` (``upload``: the body's reception
and multipart parsing up to the route; ``decode``, ``vision``, ``solve``; ``other``: the rest
of ``total``, i.e. the building/camera read, identification, covariance and the answer's
assembly; ``outside``: the client's wall minus ``total``, i.e. HTTP parsing, the answer's
serialisation and loopback), then the server threads that used the most CPU.

Run: ``.venv/bin/python tests/benchmarks/bench_endpoint.py [--repeat 5] [--frames 4]
[--data /tmp/onelamp-bench-frames] [--server-env OPENBLAS_NUM_THREADS=1]``.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import cv2
import httpx
import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from tests.benchmarks.readiness import READY_TIMEOUT_S, wait_ready  # noqa: E402
from tests.realdata import data_set  # noqa: E402

ADMIN = "bench-endpoint-admin-key-0123456789abcdef"
SETS = ("real", "chen2024", "building", "multi", "cheng2024")
TRANSPORTS = ("body", "multipart")
STAGES = ("upload", "decode", "vision", "solve", "other", "outside")


@dataclass
class Upload:
    """One frame to send: its bytes and meta, and the measurements taken of it."""

    group: str
    name: str
    data: bytes
    meta: dict[str, Any]
    transport: str = "multipart"  # or "body": the frame as the whole body (X-Frame-Meta)
    failed: bool = False
    dec_cpu: list[float] = field(default_factory=list)
    dec_wall: list[float] = field(default_factory=list)
    srv_cpu: list[float] = field(default_factory=list)  # threads' schedstat, per request
    proc_cpu: list[float] = field(default_factory=list)  # /proc/<pid>/stat, per request
    # The same upload with a meta the route refuses (422) once the body is parsed.
    up_cpu: list[float] = field(default_factory=list)
    up_wall: list[float] = field(default_factory=list)
    wall: list[float] = field(default_factory=list)
    stages: dict[str, list[float]] = field(default_factory=dict)
    answer: str = ""


# ----------------------------------------------------------------------------- server


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextmanager
def server(
    workdir: Path,
    extra_env: dict[str, str],
    *,
    workers: int = 1,
    uvicorn: bool = False,
    ready_timeout_s: float = READY_TIMEOUT_S,
) -> Iterator[tuple[int, str]]:
    """``python -m server serve`` (or, with ``uvicorn``, ``python -m uvicorn server.main:app``
    after ``python -m server migrate``) on loopback; yields (pid, base URL)."""
    port = _free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith(("ONELAMP_", "PROMETHEUS_"))}
    env.update(
        {
            "ONELAMP_ADMIN_KEY": ADMIN,
            "ONELAMP_DATA_DIR": str(workdir),
            "ONELAMP_RATE_LIMIT_ENABLED": "false",
            "ONELAMP_LOG_LEVEL": "warning",
            **extra_env,
        }
    )
    if uvicorn:
        subprocess.run([sys.executable, "-m", "server", "migrate"], cwd=ROOT, env=env, check=True)
        command = ["-m", "uvicorn", "server.main:app", "--log-level", "warning"]
    else:
        command = ["-m", "server", "serve", "--no-demo"]
    command += ["--port", str(port), "--workers", str(workers)]
    log = workdir / "server.log"
    with log.open("w") as out:
        proc = subprocess.Popen(
            [sys.executable, *command],
            cwd=ROOT,
            env=env,
            stdout=out,
            stderr=subprocess.STDOUT,
        )
    base = f"http://127.0.0.1:{port}"
    try:
        wait_ready(proc, base, timeout_s=ready_timeout_s, log=log)
        yield proc.pid, base
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _descendants(pid: int) -> list[int]:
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


def thread_cpu_ns(pid: int) -> dict[tuple[int, int], int]:
    """CPU time (ns) so far of every live thread of ``pid`` and its children, by (pid, tid)."""
    out = {}
    for p in _descendants(pid):
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                out[(p, int(task.name))] = int((task / "schedstat").read_text().split()[0])
            except (OSError, ValueError):
                continue  # exited meanwhile
    return out


def process_cpu_s(pid: int) -> float:
    """utime + stime of ``pid`` and its children, exited threads included (clock ticks)."""
    tick = os.sysconf("SC_CLK_TCK")
    total = 0.0
    for p in _descendants(pid):
        try:
            fields = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += (int(fields[11]) + int(fields[12])) / tick
    return total


def thread_names(pid: int) -> dict[tuple[int, int], str]:
    out = {}
    for p in _descendants(pid):
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                out[(p, int(task.name))] = (task / "comm").read_text().strip()
            except OSError:
                continue
    return out


# ----------------------------------------------------------------------------- frames


def real_uploads(client: httpx.Client) -> list[Upload]:
    folder = data_set("luxapose")
    if not (folder / "rig.json").exists():
        print(f"real: skipped, no Luxapose data at {folder}")
        return []
    rig = json.loads((folder / "rig.json").read_text())
    camera = json.loads((folder / "camera.json").read_text())
    bid = rig["building_id"]
    setup = [("/v1/buildings", {"building_id": bid, "name": "Luxapose rig"})]
    setup.append((f"/v1/buildings/{bid}/levels", {"ordinal": 0, "short_name": "G"}))
    setup += [(f"/v1/buildings/{bid}/lamps", {**lp, "level": 0}) for lp in rig["lamps"]]
    setup.append(("/v1/cameras", camera))
    for path, body in setup:
        r = client.post(path, json=body)
        if r.status_code >= 300:
            raise SystemExit(f"set-up {path}: {r.status_code} {r.text}")
    meta = {"building_id": bid, "camera_id": camera["camera_id"]}
    return [Upload("real", p.name, p.read_bytes(), meta) for p in sorted(folder.glob("*.jpg"))]


def _multi_lamp_scenario(seed: int, n: int) -> Any:
    """The ``building`` scenario with office poses that see >= 3 lamps whole: the phone
    1.9-2.3 m below the ceiling, tilted a little."""
    from client.sim.geometry import Pose, disc_visibility
    from client.sim.scenarios import PoseSpec, build_scenario

    rng = np.random.default_rng(seed)
    scen = build_scenario("building", rng)
    cam, office = scen.camera, scen.lamps_on_level(1)
    poses: list[PoseSpec] = []
    for _ in range(100_000):
        if len(poses) >= n:
            break
        x, y = rng.uniform(1.0, 11.0), rng.uniform(1.5, 7.5)
        z = 3.5 + 2.8 - rng.uniform(1.9, 2.3)
        yaw = rng.uniform(-180.0, 180.0)
        pitch, roll = np.clip(rng.normal(0.0, 6.0, size=2), -15.0, 15.0)
        pose = Pose.from_euler(
            (float(x), float(y), float(z)), float(yaw), float(pitch), float(roll)
        )
        whole = sum(
            disc_visibility(lp.position, lp.normal, lp.diameter_m, pose, cam, cam.width, cam.height)
            == "full"
            for lp in office
        )
        if whole >= 3:
            poses.append(PoseSpec(pose, {"area": "office", "lamps": whole}, level=1))
    return replace(scen, poses=tuple(poses))


def rendered_uploads(
    client: httpx.Client, group: str, base: Path, seed: int, n: int
) -> list[Upload]:
    from client import OneLampClient
    from client.evaluate.setup import setup_scenario
    from client.sim.dataset import generate_dataset, load_dataset, simulate

    out = base / f"{group}-seed{seed}-n{n}"
    if not (out / "truth.jsonl").exists():
        t0 = time.perf_counter()
        if group == "multi":
            data_rng = np.random.default_rng(seed).spawn(2)[1]
            generate_dataset(_multi_lamp_scenario(seed, n), out, data_rng, seed=seed)
        else:
            simulate(group, out, seed, limit=n)
        print(f"{group}: rendered {n} frames in {time.perf_counter() - t0:.0f} s into {out}")
    dataset = load_dataset(out)
    with OneLampClient(str(client.base_url), ADMIN) as admin:
        setup_scenario(admin, dataset.scenario)
    return [
        Upload(
            group,
            f"{group}/{f.frame_id}",
            f.path.read_bytes(),
            {**f.meta_body(), "algorithm": "auto", "mode": "best"},
        )
        for f in dataset.frames
        if f.path is not None
    ]


# ----------------------------------------------------------------------------- measuring


def send(client: httpx.Client, up: Upload, meta: str) -> httpx.Response:
    """One upload of the frame, in the upload's transport (docs/api.md#frame-uploads)."""
    if up.transport == "body":
        ctype = "image/png" if up.data.startswith(b"\x89PNG") else "image/jpeg"
        return client.post(
            "/v1/locate/frame",
            content=up.data,
            headers={"Content-Type": ctype, "X-Frame-Meta": meta},
        )
    return client.post(
        "/v1/locate/frame",
        files={"image": ("frame.jpg", up.data, "image/jpeg")},
        data={"meta": meta},
    )


def measure(client: httpx.Client, pid: int, ups: list[Upload], repeat: int) -> None:
    """``repeat`` rounds (after a warm-up) of the decode floor, then each of ``ups`` (the same
    frame in each transport), interleaved."""
    buf = np.frombuffer(ups[0].data, np.uint8)
    for i in range(repeat + 1):  # the first is a warm-up
        w0, c0 = time.perf_counter(), time.thread_time()
        cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
        dec = (time.thread_time() - c0, time.perf_counter() - w0)
        for up in ups:
            if not up.failed:
                _request(client, pid, up, warm_up=i == 0, dec=dec)


def _request(
    client: httpx.Client, pid: int, up: Upload, *, warm_up: bool, dec: tuple[float, float]
) -> None:
    """One located request and one refused on its meta (the upload alone), measured."""
    before, proc_before = thread_cpu_ns(pid), process_cpu_s(pid)
    t0 = time.perf_counter()
    r = send(client, up, json.dumps(up.meta))
    wall = time.perf_counter() - t0
    after, proc_after = thread_cpu_ns(pid), process_cpu_s(pid)
    if r.status_code != 200:
        up.answer = f"{r.status_code} {r.json().get('title', r.text[:80])}"
        up.failed = True
        return
    body = r.json()
    up.answer = f"{body['algorithm']}, {len(body['lamps'])} lamp(s)"
    if warm_up:
        return
    up.dec_cpu.append(dec[0])
    up.dec_wall.append(dec[1])
    up.wall.append(wall)
    up.srv_cpu.append(sum(ns - before.get(k, 0) for k, ns in after.items()) / 1e9)
    up.proc_cpu.append(proc_after - proc_before)
    t = body["timing_ms"]
    known = sum(t.get(k, 0.0) for k in ("upload", "decode", "vision", "solve"))
    parts = {
        "upload": t.get("upload", float("nan")),
        "decode": t["decode"],
        "vision": t["vision"],
        "solve": t["solve"],
        "other": t["total"] - known,
        "outside": wall * 1e3 - t["total"],
    }
    for k, v in parts.items():
        up.stages.setdefault(k, []).append(v)
    # The upload alone: received and parsed, then refused on its meta.
    before, t0 = thread_cpu_ns(pid), time.perf_counter()
    r = send(client, up, "{}")
    up.up_wall.append(time.perf_counter() - t0)
    after = thread_cpu_ns(pid)
    assert r.status_code == 422, r.text
    up.up_cpu.append(sum(ns - before.get(k, 0) for k, ns in after.items()) / 1e9)


def _med(xs: list[float]) -> float:
    return statistics.median(xs) if xs else float("nan")


def _mean(xs: list[float]) -> float:
    return statistics.fmean(xs) if xs else float("nan")


def server_cpu(u: Upload) -> float:
    """Server CPU per request (s): the mean of ``/proc/<pid>/stat`` over the frame's requests
    (complete, exited threads included; clock ticks, so averaged rather than a median)."""
    return _mean(u.proc_cpu)


def report(uploads: list[Upload]) -> None:
    ok = [u for u in uploads if u.srv_cpu]
    print("\nPer frame (ms): imdecode CPU and wall (medians), server CPU per request (stat: mean"
          " of /proc/<pid>/stat; thr: median of the threads' schedstat), wall per request")  # fmt: skip
    print(f"{'frame':30s} {'dec cpu':>7s} {'dec wall':>8s} {'srv stat':>8s} {'srv thr':>7s}"
          f" {'wall':>7s} {'cpu/dec':>7s} {'wall/dec':>8s}  answer")  # fmt: skip
    for u in uploads:
        name = f"{u.name} {u.transport}"
        if not u.srv_cpu:
            print(f"{name:30s} {'-':>7s}  {u.answer}")
            continue
        dc, dw, st, w = (1e3 * _med(x) for x in (u.dec_cpu, u.dec_wall, u.srv_cpu, u.wall))
        sc = 1e3 * server_cpu(u)
        print(f"{name:30s} {dc:7.1f} {dw:8.1f} {sc:8.1f} {st:7.1f} {w:7.1f} {sc / dc:7.2f}"
              f" {w / dw:8.2f}  {u.answer}")  # fmt: skip

    print("\nPer frame set: ratios are medians over its frames of the per-frame ratios (server"
          " CPU / imdecode CPU, wall / imdecode wall); times and stages medians in ms")  # fmt: skip
    head = " ".join(f"{s:>7s}" for s in STAGES)
    print(f"{'set':20s} {'n':>2s} {'cpu/dec':>7s} {'wall/dec':>8s} {'srv cpu':>8s} {'wall':>7s}"
          f" {'imdec':>6s} | {head} | {'up cpu':>6s} {'up wall':>7s}")  # fmt: skip
    for group, transport in [(g, t) for g in SETS for t in TRANSPORTS]:
        us = [u for u in ok if u.group == group and u.transport == transport]
        if not us:
            continue
        cpu_ratio = _med([server_cpu(u) / _med(u.dec_cpu) for u in us])
        wall_ratio = _med([_med(u.wall) / _med(u.dec_wall) for u in us])
        sc = 1e3 * _med([server_cpu(u) for u in us])
        w = 1e3 * _med([_med(u.wall) for u in us])
        d = 1e3 * _med([_med(u.dec_cpu) for u in us])
        stages = " ".join(f"{_med([_med(u.stages[s]) for u in us]):7.1f}" for s in STAGES)
        upc = 1e3 * _med([_med(u.up_cpu) for u in us])
        upw = 1e3 * _med([_med(u.up_wall) for u in us])
        print(f"{group + ' ' + transport:20s} {len(us):2d} {cpu_ratio:7.2f} {wall_ratio:8.2f} {sc:8.1f} {w:7.1f}"
              f" {d:6.1f} | {stages} | {upc:6.1f} {upw:7.1f}")  # fmt: skip
    print(
        "stages: upload = reception (+ multipart parsing) up to the route; other = total - upload"
        " - decode - vision - solve; outside = client wall - total (HTTP, serialisation, loopback);"
        " up cpu / up wall = server CPU and wall of the same upload refused on its meta (422) once"
        " parsed: reception and multipart parsing alone"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5, help="requests per frame (plus a warm-up)")
    ap.add_argument("--frames", type=int, default=4, help="rendered frames per set")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--sets", default=",".join(SETS), help=f"comma-separated, of {SETS}")
    ap.add_argument("--data", type=Path, help="keep rendered frames here (reused)")
    ap.add_argument(
        "--transports",
        default=",".join(TRANSPORTS),
        help=f"comma-separated, of {TRANSPORTS}: each frame is sent in each, interleaved",
    )
    ap.add_argument(
        "--server-env",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="extra environment of the server (repeatable), e.g. OPENBLAS_NUM_THREADS=1",
    )
    ap.add_argument(
        "--ready-timeout",
        type=float,
        default=READY_TIMEOUT_S,
        help="seconds to wait for the server's /readyz (a loaded machine starts it slowly)",
    )
    args = ap.parse_args()
    sets = [s for s in args.sets.split(",") if s]
    unknown = set(sets) - set(SETS)
    if unknown:
        ap.error(f"unknown sets {sorted(unknown)}")
    transports = [t for t in args.transports.split(",") if t]
    if set(transports) - set(TRANSPORTS) or not transports:
        ap.error(f"transports must be of {TRANSPORTS}")
    extra_env = dict(kv.split("=", 1) for kv in args.server_env)
    cv2.setNumThreads(1)
    with tempfile.TemporaryDirectory(prefix="onelamp-bench-endpoint-") as tmp:
        frames_dir = args.data or Path(tmp) / "frames"
        frames_dir.mkdir(parents=True, exist_ok=True)
        with (
            server(Path(tmp), extra_env, ready_timeout_s=args.ready_timeout) as (pid, base),
            httpx.Client(base_url=base, headers={"X-API-Key": ADMIN}, timeout=120) as client,
        ):
            uploads: list[Upload] = []
            for group in sets:
                if group == "real":
                    uploads += real_uploads(client)
                else:
                    uploads += rendered_uploads(client, group, frames_dir, args.seed, args.frames)
            print(
                f"Server pid {pid}, {len(thread_names(pid))} threads; extra env {extra_env or '-'};"
                f" {len(uploads)} frames x {args.repeat} requests, concurrency 1"
            )
            cpu0 = thread_cpu_ns(pid)
            # Fresh measurement lists per transport (dataclasses.replace would share them).
            sent_as = [
                [Upload(up.group, up.name, up.data, up.meta, transport=t) for t in transports]
                for up in uploads
            ]
            for ups in sent_as:
                measure(client, pid, ups, args.repeat)
            cpu1 = thread_cpu_ns(pid)
            uploads = [up for ups in sent_as for up in ups]
            names = thread_names(pid)
        report(uploads)
        sent = len(uploads) * (args.repeat + 1)
        used = sorted(((cpu1[k] - cpu0.get(k, 0), k) for k in cpu1), reverse=True)
        print(f"Server threads by CPU over all {sent} requests (ms per request; live threads):")
        for ns, k in used[:6]:
            print(f"  {names.get(k, '?'):16s} tid {k[1]:7d} {ns / 1e6 / max(sent, 1):8.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
