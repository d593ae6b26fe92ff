"""Frame-path benchmark (docs/simulator.md#benchmark-protocols): not a test, a script that prints ratios measured
side by side in one run.

Frames:

* the three real 33 MP Luxapose frames, ``small_blob.jpg``, ``2014-02-27--18-15-03-62.jpg``
  and ``2014-02-27--18-16-34-97.jpg`` (the data directory of ``tests/realdata.py``);
* a 13 MP ``chen2024``-like frame (one ITF lamp and its beacon: the single-lamp case the
  service is built for) and a 12 MP frame holding three large lamps (the multi-lamp stress
  case), drawn by ``tests.vision.synth``;
* ``--scenario-frames`` rendered frames of each of ``chen2024`` (13 MP) and ``cheng2024``
  (12 MP) from the simulator (``client.sim.dataset.simulate(name, dir, seed=--seed,
  frames=True)``), the frames the issue's 1.3 target is stated on.

For each frame it times, interleaved, ``--repeat`` times (``--scenario-repeat`` for the
rendered scenario frames):

* ``imdecode``: ``cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)``, the floor;
* ``onelamp``: :func:`server.vision.decode.decode_grey` (header checks + decode) followed by
  :func:`server.vision.pipeline.extract_lamps`, as ``POST /v1/locate/frame`` calls them;
* ``luxapose``: Luxapose's published approach on the same bytes (see
  :func:`luxapose_baseline`);

and prints medians of process CPU time (robust to other load on a shared machine; every
pipeline here is single-threaded, ``cv2.setNumThreads(--threads)``) and of wall-clock time,
onelamp's time divided by the decode's (target: median <= 1.3), Luxapose's time divided by
onelamp's (target: >= 5), the same for the work after the decode, and the lamps each reports
against the truth: *false* lamps are reports that do not claim a true lamp of their own
(duplicates, halos, reflections; for the real frames also a frequency more than 5 % off the
rig lamp's).

Then the extra peak memory of a worker decoding and processing the 12 MP frame, measured in
a fresh subprocess two ways: ``tracemalloc`` (numpy-side allocations, which include OpenCV
outputs) and the kernel's resident-set high-water mark (``VmHWM`` after resetting it through
``/proc/self/clear_refs``; falls back to a ``getrusage`` delta), both against the grey frame's
size (target <= 4x), once for ``extract_lamps`` alone and once for decode + ``extract_lamps``
(the decoded frame itself is 1x of that).

Run: ``.venv/bin/python tests/benchmarks/bench_frame.py [--repeat 7] [--scenario-frames 10]``.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from scipy import signal as sps

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from server.vision.decode import decode_grey  # noqa: E402
from server.vision.pipeline import extract_lamps  # noqa: E402
from tests.realdata import data_set  # noqa: E402
from tests.vision.synth import Frame, Itf, Lamp, Pwm, render  # noqa: E402

LUXAPOSE = data_set("luxapose")
# Lamp centres in the stored pixel grid (to a few px) and the rig frequency of each, as the
# real-frame tests identify them (tests/frames/test_luxapose_frames.py).
REAL_TRUTH = {
    "small_blob.jpg": [
        ((3987, 600), 2000.0),
        ((3787, 2569), 4000.0),
        ((6150, 2690), 2500.0),
        ((1460, 2388), 3500.0),
        ((3660, 3550), 3000.0),
    ],
    "2014-02-27--18-15-03-62.jpg": [
        ((2832, 3734), 3000.0),
        ((3809, 2996), 4000.0),
        ((2974, 2061), 3500.0),
    ],
    # f2000's image spans about two stripe periods
    "2014-02-27--18-16-34-97.jpg": [
        ((3162, 4404), 4000.0),
        ((1937, 4527), 3500.0),
        ((3264, 5633), 3000.0),
        ((3059, 3194), 2000.0),
    ],
}
MATCH_PX = 60.0  # a report claims a true lamp within this distance of its centre
FREQ_TOL = 0.05


@dataclass
class Case:
    """One frame: its bytes, what the service would pass, and the lamps truly in it."""

    name: str
    data: bytes
    row_time_s: float
    exposure_s: float | None
    group: str  # "real", "synthetic", or the scenario name
    truth: list[tuple[tuple[float, float], float | None]]  # (centre_px, PWM Hz or None)
    rolling_axis: str | None = None
    expected: list[dict] | None = None
    times: dict[str, list[float]] = field(default_factory=dict)


# ----------------------------------------------------------------------------- frames


def synthetic_chen(quality: int = 92) -> tuple[bytes, float, float]:
    """The ``chen2024`` set-up (docs/simulator.md#chen2024): 4160x3120 (13 MP), one 250-px ITF lamp
    (code 47, 20 kHz units) with its beacon at the rim, 10 us rows, 80 us exposure."""
    h, w = 3120, 4160
    grey = np.random.default_rng(2).integers(2, 9, (h, w), dtype=np.uint8)
    lamp = Lamp(
        (250.0, 250.0),
        250.0,
        249.0,
        0.0,
        Itf("47", 20000.0),
        beacon=(400.0, 250.0),
        beacon_diameter=21.0,
    )
    u, v = 2615, 1917
    frame = Frame(500, 500, [lamp], row_time_s=10e-6, exposure_s=80e-6, t0_s=v * 10e-6)
    patch = render(frame)
    sl = np.s_[v - 250 : v + 250, u - 250 : u + 250]
    grey[sl] = np.maximum(grey[sl], patch)
    ok, buf = cv2.imencode(".jpg", grey, [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok
    return buf.tobytes(), 10e-6, 80e-6


def synthetic_12mp(quality: int = 92) -> tuple[bytes, float, float]:
    """4000x3000 JPEG with three large lamps (two PWM, one ITF with a beacon): the
    multi-lamp stress case; row time 10 us."""
    h, w = 3000, 4000
    rng = np.random.default_rng(1)
    grey = rng.integers(2, 9, (h, w), dtype=np.uint8)
    patches = [
        ((900, 700), Lamp((250.0, 250.0), 300.0, 270.0, 30.0, Pwm(2000.0, 0.5))),
        ((2300, 1500), Lamp((250.0, 250.0), 180.0, 170.0, 0.0, Pwm(3500.0, 0.5))),
        (
            (1500, 2600),
            Lamp(
                (250.0, 250.0),
                250.0,
                250.0,
                0.0,
                Itf("47", 20000.0),
                beacon=(400.0, 250.0),
                beacon_diameter=21.0,
            ),
        ),
    ]
    for (u, v), lamp in patches:
        frame = Frame(500, 500, [lamp], row_time_s=10e-6, exposure_s=80e-6, t0_s=v * 10e-6)
        patch = render(frame)
        grey[v - 250 : v + 250, u - 250 : u + 250] = np.maximum(
            grey[v - 250 : v + 250, u - 250 : u + 250], patch
        )
    ok, buf = cv2.imencode(".jpg", grey, [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok
    return buf.tobytes(), 10e-6, 80e-6


def real_cases() -> list[Case]:
    cam = json.loads((LUXAPOSE / "camera.json").read_text())
    return [
        Case(
            name,
            (LUXAPOSE / name).read_bytes(),
            cam["row_time_s"],
            cam["exposure_s"],
            "real",
            truth,
        )
        for name, truth in REAL_TRUTH.items()
    ]


def synthetic_cases() -> list[Case]:
    data, rt, ex = synthetic_chen()
    chen = Case("synthetic-13MP-chen.jpg", data, rt, ex, "synthetic", [((2615, 1917), None)])
    data, rt, ex = synthetic_12mp()
    three = Case(
        "synthetic-12MP-3lamps.jpg",
        data,
        rt,
        ex,
        "synthetic",
        [((900, 700), 2000.0), ((2300, 1500), 3500.0), ((1500, 2600), None)],
    )
    return [chen, three]


def scenario_cases(name: str, base: Path, seed: int, n: int) -> list[Case]:
    """Rendered frames of a simulator scenario, with the lamps wholly in view as truth."""
    from client.sim.dataset import simulate

    out = base / f"{name}-seed{seed}-n{n}"
    if not (out / "truth.jsonl").exists():
        simulate(name, out, seed=seed, frames=True, limit=n)
    sc = json.loads((out / "scenario.json").read_text())
    cam = sc["camera"]
    mods = {lp["lamp_id"]: lp["modulation"] for lp in sc["lamps"]}
    cases = []
    for raw in (out / "truth.jsonl").read_text().splitlines():
        line = json.loads(raw) if raw.strip() else {}
        if not line.get("file"):
            continue
        truth = []
        for tf in line["truth"]["features"]:
            m = mods[tf["lamp_id"]]
            freq = float(m["frequency_hz"]) if m.get("scheme") == "pwm" else None
            truth.append((tuple(tf["ellipse"]["center_px"]), freq))
        cases.append(
            Case(
                f"{name}/{line['file']}",
                (out / line["file"]).read_bytes(),
                cam["row_time_s"],
                cam.get("exposure_s"),
                name,
                truth,
                rolling_axis=line["meta"].get("rolling_axis"),
                expected=list(mods.values()),
            )
        )
    return cases


# ----------------------------------------------------------------------------- pipelines


def _disc_template_centre(patch: np.ndarray) -> tuple[int, int] | None:
    """Luxapose's centre refinement: shrink a filled-disc template one pixel at a time while
    the best cross-correlation (``TM_CCORR``) keeps up with the disc's area; return the last
    good disc's centre in ``patch`` (``None`` when OpenCV refuses the sizes, which Luxapose
    also catches and drops)."""
    radius = patch.shape[0] // 2
    last: tuple[int, float, tuple[int, int], float] | None = None
    while radius > 0:
        template = np.zeros((2 * radius + 1, 2 * radius + 1), np.uint8)
        cv2.circle(template, (radius, radius), radius, 255, -1)
        try:
            res = cv2.matchTemplate(patch, template, cv2.TM_CCORR)
        except cv2.error:
            return None
        _, best, _, loc = cv2.minMaxLoc(res)
        area = math.pi * radius**2
        if last is not None and best <= last[1] * (0.4 * area + 0.6 * last[3]) / last[3]:
            r, _, (lx, ly), _ = last
            return lx + r, ly + r
        last = (radius, best, loc, area)
        radius -= 1
    return None


def luxapose_baseline(buf: np.ndarray, row_time_s: float) -> list[tuple[float, float, float]]:
    """Luxapose's published approach (lab11/vlc-localization, ``processing/processors/
    opencv_fft.py``, the adaptive-threshold version), written here from its steps: grey
    decode; turn to portrait; whole-frame 50x50 box blur; adaptive mean threshold, 101-px
    block, C = 2; contours; per contour the minimum enclosing circle, dropped when its radius
    is <= 33 px, it touches the 10-px frame border, or it fills < 50 % of the circle; the
    blob's square patch summed across the rolling axis, mean removed, Hamming window, an
    NFFT-2^14 FFT and its highest local maximum as the frequency; and the shrinking-disc
    template match for the centre.

    Returns ``(x, y, frequency_hz)`` per reported lamp in the *stored* pixel grid.
    """
    grey = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
    stored_h = grey.shape[0]
    turned = grey.shape[1] > grey.shape[0]
    if turned:
        grey = np.rot90(grey, 3)
    blurred = cv2.blur(grey, (50, 50))
    mask = cv2.adaptiveThreshold(
        blurred, 255, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY, 101, 2
    )
    contours, _ = cv2.findContours(mask, cv2.RETR_LIST, cv2.CHAIN_APPROX_SIMPLE)
    h, w = grey.shape
    nfft = 2**14
    freqs = 0.5 / row_time_s * np.linspace(0, 1, nfft // 2 + 1)
    found = []
    for c in contours:
        (x, y), radius = cv2.minEnclosingCircle(c)
        r = int(radius)
        pts = c.reshape(-1, 2)
        if r <= 33 or pts.min() < 10 or (pts[:, 0] > w - 10).any() or (pts[:, 1] > h - 10).any():
            continue
        if cv2.contourArea(c) / (math.pi * r * r) < 0.5:
            continue
        cx, cy = int(x), int(y)
        r0, r1, c0, c1 = max(0, cy - r), min(h - 1, cy + r), max(0, cx - r), min(w - 1, cx + r)
        patch = np.ascontiguousarray(grey[r0:r1, c0:c1])
        profile = patch.sum(axis=0, dtype=np.float64)
        profile -= profile.mean()
        windowed = profile * np.hamming(profile.size) * 5
        spec = 2 * np.abs(np.fft.fft(windowed, nfft)[: nfft // 2 + 1]) / profile.size
        peaks = sps.argrelmax(spec)[0]
        f = float(freqs[peaks[np.argmax(spec[peaks])]]) if peaks.size else float("nan")
        refined = _disc_template_centre(patch)
        if refined is not None:
            x, y = c0 + refined[0], r0 + refined[1]
        # Back to the stored grid: rot90(k=3) maps stored (u, v) to portrait (H-1-v, u).
        found.append((y, stored_h - 1 - x, f) if turned else (x, y, f))
    return found


def onelamp(case: Case) -> tuple[object, float]:
    """The service's frame path; also returns the decode's share (s, process time)."""
    p0 = time.process_time()
    grey = decode_grey(case.data)
    p1 = time.process_time()
    res = extract_lamps(
        grey,
        row_time_s=case.row_time_s,
        exposure_s=case.exposure_s,
        rolling_axis=case.rolling_axis,
        expected=case.expected,
    )
    return res, p1 - p0


def false_lamps(case: Case, reports: list[tuple[float, float, float | None]]) -> int:
    """Reports that claim no true lamp of their own (nearest unclaimed within MATCH_PX, and
    for PWM truth with a known frequency also within FREQ_TOL when the report has one)."""
    claimed: set[int] = set()
    false = 0
    for x, y, f in reports:
        best = None
        for k, ((tx, ty), tf) in enumerate(case.truth):
            d = math.hypot(x - tx, y - ty)
            if k in claimed or d > MATCH_PX:
                continue
            if tf is not None and f is not None and abs(f / tf - 1) > FREQ_TOL:
                continue
            if best is None or d < best[0]:
                best = (d, k)
        if best is None:
            false += 1
        else:
            claimed.add(best[1])
    return false


def onelamp_reports(res) -> list[tuple[float, float, float | None]]:
    """Each lamp's centre and frequency: the registered one it was identified as, else the
    measured one (the frame path names lamps by identity, not by the rounded reading)."""
    out = []
    for lamp in res.lamps:
        sig = lamp.signal.as_dict() if lamp.signal else {}
        best = lamp.identity.best
        named = best.signal.get("frequency_hz") if lamp.identity.identified and best else None
        out.append((*lamp.center_px, named if named is not None else sig.get("frequency_hz")))
    return out


# ----------------------------------------------------------------------------- memory


_MEMORY_CHILD = r"""
import json, sys, tracemalloc, resource
sys.path.insert(0, {root!r})
from tests.benchmarks.bench_frame import synthetic_12mp
from server.vision.decode import decode_grey
from server.vision.pipeline import extract_lamps
data, rt, ex = synthetic_12mp()
grey = decode_grey(data)
extract_lamps(grey, row_time_s=rt, exposure_s=ex)  # warm-up: imports, caches
with_decode = {with_decode!r}
if with_decode:
    frame_bytes = grey.nbytes
    del grey
def status(key):
    for line in open("/proc/self/status"):
        if line.startswith(key):
            return int(line.split()[1]) * 1024
rss_before = status("VmRSS:")
try:
    open("/proc/self/clear_refs", "w").write("5")  # reset VmHWM to the current RSS
    method = "VmHWM after clear_refs"
except OSError:
    method = "getrusage ru_maxrss delta"
ru_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
tracemalloc.start()
if with_decode:
    grey = decode_grey(data)
else:
    frame_bytes = grey.nbytes
r = extract_lamps(grey, row_time_s=rt, exposure_s=ex)
_, traced_peak = tracemalloc.get_traced_memory()
tracemalloc.stop()
if method.startswith("VmHWM"):
    rss_extra = status("VmHWM:") - rss_before
else:
    rss_extra = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 - ru_before
print(json.dumps({{"frame_bytes": frame_bytes, "tracemalloc_peak": traced_peak,
                  "rss_extra": rss_extra, "rss_method": method, "lamps": len(r.lamps)}}))
"""


def measure_memory(with_decode: bool) -> dict:
    child = _MEMORY_CHILD.format(root=str(ROOT), with_decode=with_decode)
    out = subprocess.run([sys.executable, "-c", child], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


# ----------------------------------------------------------------------------- endpoint


def endpoint_ratios(repeat: int, db_dir: Path) -> list[str]:
    """``POST /v1/locate/frame`` on the real frames, in-process on a migrated SQLite app with
    the Luxapose rig registered: the server's own ``timing_ms.total`` (from the request's
    arrival: multipart parsing, key check, decode, vision, identification, the multi-lamp
    solve) against ``cv2.imdecode`` of the same bytes, interleaved, wall clock."""
    import warnings

    with warnings.catch_warnings():  # starlette's note about its httpx test transport
        warnings.simplefilter("ignore")
        from fastapi.testclient import TestClient

    from server.app import create_app
    from server.db.migrate import upgrade
    from server.db.session import make_engine
    from server.settings import Settings

    url = f"sqlite:///{db_dir / 'bench-frame.sqlite3'}"
    engine = make_engine(url)
    upgrade(engine)
    engine.dispose()
    key = "bench-frame-admin-key-0123456789abcdef"
    settings = Settings(database_url=url, admin_key=key, seed_demo=False, rate_limit_enabled=False)
    rig = json.loads((LUXAPOSE / "rig.json").read_text())
    camera = json.loads((LUXAPOSE / "camera.json").read_text())
    lines = []
    with TestClient(create_app(settings), raise_server_exceptions=False) as client:
        client.headers["X-API-Key"] = key
        bid = rig["building_id"]
        setup = [("/v1/buildings", {"building_id": bid, "name": "Luxapose rig"})]
        setup.append((f"/v1/buildings/{bid}/levels", {"ordinal": 0, "short_name": "G"}))
        setup += [(f"/v1/buildings/{bid}/lamps", {**lp, "level": 0}) for lp in rig["lamps"]]
        setup.append(("/v1/cameras", camera))
        for path, body in setup:
            r = client.post(path, json=body)
            if r.status_code >= 300:
                raise SystemExit(f"set-up {path}: {r.status_code} {r.text}")
        meta = json.dumps({"building_id": bid, "camera_id": camera["camera_id"]})
        for name in REAL_TRUTH:
            data = (LUXAPOSE / name).read_bytes()
            buf = np.frombuffer(data, np.uint8)
            dec, total, stages = [], [], []
            for _ in range(repeat + 1):  # the first is a warm-up
                t0 = time.perf_counter()
                cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
                dec.append(time.perf_counter() - t0)
                r = client.post(
                    "/v1/locate/frame",
                    files={"image": (name, data, "image/jpeg")},
                    data={"meta": meta},
                )
                if r.status_code != 200:
                    raise SystemExit(f"{name}: {r.status_code} {r.text}")
                timing = r.json()["timing_ms"]
                total.append(timing["total"] / 1e3)
                stages.append(timing)
            d, t = statistics.median(dec[1:]) * 1e3, statistics.median(total[1:]) * 1e3
            last = stages[-1]
            lines.append(
                f"{name:34s} imdecode {d:6.1f} ms  server total {t:6.1f} ms  ratio {t / d:.2f}"
                f"  (last: decode {last['decode']:.1f}, vision {last['vision']:.1f},"
                f" solve {last['solve']:.1f})  {r.json()['algorithm']}"
            )
    return lines


# ----------------------------------------------------------------------------- main


def measure(case: Case, repeat: int) -> dict[str, float]:
    """Interleaved runs; medians in ms (``cpu_*`` process time, ``wall_*`` wall clock)."""
    buf = np.frombuffer(case.data, np.uint8)
    keys = ("imdecode", "onelamp", "onelamp_decode", "luxapose")
    cpu: dict[str, list[float]] = {k: [] for k in keys}
    wall: dict[str, list[float]] = {k: [] for k in keys}
    res = lux = None
    onelamp(case)  # warm-up
    for _ in range(repeat):
        t0, p0 = time.perf_counter(), time.process_time()
        cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
        t1, p1 = time.perf_counter(), time.process_time()
        res, own_decode = onelamp(case)
        t2, p2 = time.perf_counter(), time.process_time()
        lux = luxapose_baseline(buf, case.row_time_s)
        t3, p3 = time.perf_counter(), time.process_time()
        for k, c, t in (
            ("imdecode", p1 - p0, t1 - t0),
            ("onelamp", p2 - p1, t2 - t1),
            ("luxapose", p3 - p2, t3 - t2),
        ):
            cpu[k].append(c)
            wall[k].append(t)
        cpu["onelamp_decode"].append(own_decode)
        wall["onelamp_decode"].append(own_decode)
    out = {f"cpu_{k}": 1e3 * statistics.median(v) for k, v in cpu.items()}
    out |= {f"wall_{k}": 1e3 * statistics.median(v) for k, v in wall.items()}
    out["onelamp_lamps"] = len(res.lamps)
    out["onelamp_false"] = false_lamps(case, onelamp_reports(res))
    out["luxapose_lamps"] = len(lux)
    out["luxapose_false"] = false_lamps(case, lux)
    out["result"] = res
    out["luxapose"] = lux
    return out


def _row(case: Case, m: dict) -> str:
    d, o, lx, od = (m[f"cpu_{k}"] for k in ("imdecode", "onelamp", "luxapose", "onelamp_decode"))
    return (
        f"{case.name:34s} {d:8.1f} {o:8.1f} {o / d:6.2f} {lx:9.1f} {lx / o:7.2f}"
        f" {(lx - d) / max(o - od, 1e-3):8.1f} {m['onelamp_lamps']:3d}/{m['onelamp_false']:<3d}"
        f" {m['luxapose_lamps']:4d}/{m['luxapose_false']:<3d}"
    )


def _summary(label: str, ms: list[dict]) -> str:
    ratio = [m["cpu_onelamp"] / m["cpu_imdecode"] for m in ms]
    wall = [m["wall_onelamp"] / m["wall_imdecode"] for m in ms]
    speed = [m["cpu_luxapose"] / m["cpu_onelamp"] for m in ms]
    return (
        f"{label:24s} n={len(ms):3d}  onelamp/imdecode median {statistics.median(ratio):.2f}"
        f" (p90 {np.percentile(ratio, 90):.2f}, wall median {statistics.median(wall):.2f})"
        f"  luxapose/onelamp median {statistics.median(speed):.1f} (min {min(speed):.1f})"
        f"  false lamps onelamp {sum(m['onelamp_false'] for m in ms)},"
        f" luxapose {sum(m['luxapose_false'] for m in ms)}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--scenario-frames", type=int, default=10, help="per scenario; 0 skips")
    ap.add_argument("--scenario-repeat", type=int, default=3)
    ap.add_argument("--seed", type=int, default=7, help="simulator seed for scenario frames")
    ap.add_argument("--data", type=Path, help="keep rendered scenario frames here")
    ap.add_argument("--threads", type=int, default=1, help="cv2.setNumThreads (server cap)")
    ap.add_argument("-v", "--verbose", action="store_true", help="list every lamp reported")
    args = ap.parse_args()
    cv2.setNumThreads(args.threads)
    print(
        f"OpenCV {cv2.__version__}, threads {cv2.getNumThreads()}, repeat {args.repeat},"
        f" scenario frames {args.scenario_frames} x {args.scenario_repeat} (seed {args.seed})"
    )
    header = (
        f"{'frame':34s} {'decode':>8s} {'onelamp':>8s} {'ratio':>6s} {'luxapose':>9s}"
        f" {'speedup':>7s} {'post-dec':>8s} {'lamps/false':>7s} {'luxapose':>8s}"
    )
    print("process CPU ms (medians); ratio = onelamp / imdecode; speedup = luxapose / onelamp;")
    print("post-dec = (luxapose - imdecode) / onelamp's work after its decode")
    print(header)
    print("-" * len(header))
    groups: dict[str, list[dict]] = {}
    cases = real_cases() + synthetic_cases()
    with tempfile.TemporaryDirectory() as tmp:
        base = args.data or Path(tmp)
        if args.scenario_frames > 0:
            for name in ("chen2024", "cheng2024"):
                cases += scenario_cases(name, base, args.seed, args.scenario_frames)
        for case in cases:
            repeat = args.repeat if case.group in ("real", "synthetic") else args.scenario_repeat
            m = measure(case, repeat)
            groups.setdefault(case.group, []).append(m)
            print(_row(case, m))
            if args.verbose:
                res = m["result"]
                stages = " ".join(f"{k}={v:.1f}" for k, v in res.timings_ms.items())
                print(f"    onelamp stages (ms): {stages}")
                for lamp in res.lamps:
                    sig = lamp.signal.as_dict() if lamp.signal else None
                    print(
                        f"    onelamp  ({lamp.center_px[0]:8.1f}, {lamp.center_px[1]:8.1f})"
                        f"  {sig}  score {lamp.decode_score:.2f}  {list(lamp.flags)}"
                    )
                for x, y, f in m["luxapose"]:
                    print(f"    luxapose ({x:8.1f}, {y:8.1f})  {f:.0f} Hz")
        print()
        print("POST /v1/locate/frame, wall clock medians (server timing_ms.total / imdecode):")
        for line in endpoint_ratios(args.repeat, Path(tmp)):
            print("  " + line)
    print()
    for label, ms in groups.items():
        print(_summary(label, ms))
    for with_decode in (False, True):
        mem = measure_memory(with_decode)
        fb = mem["frame_bytes"]
        what = "decode_grey + extract_lamps" if with_decode else "extract_lamps alone"
        print(
            f"12 MP {what}: extra peak memory tracemalloc {mem['tracemalloc_peak'] / 1e6:.2f} MB"
            f" ({mem['tracemalloc_peak'] / fb:.2f} x frame), RSS {mem['rss_extra'] / 1e6:.2f} MB"
            f" ({mem['rss_extra'] / fb:.2f} x frame; {mem['rss_method']});"
            f" frame {fb / 1e6:.1f} MB"
        )


if __name__ == "__main__":
    main()
