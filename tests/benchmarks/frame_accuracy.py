"""Frame-path accuracy on rendered frames (docs/algorithms.md#frame-pipeline, docs/simulator.md): not a test, a script
that prints its figures side by side from one run.

Run (the figures quoted in reviews come from exactly this command)::

    .venv/bin/python tests/benchmarks/frame_accuracy.py --frames 100 --seed 7

It renders ``chen2024`` and ``cheng2024`` with ``client.sim.dataset.simulate(name, out,
seed=7, frames=True, limit=100)`` into a temporary directory (``--data DIR`` keeps and reuses
them), then measures, for each scenario:

1. **Vision** (``decode_grey`` + ``extract_lamps`` exactly as ``POST /v1/locate/frame`` calls
   them: rolling axis from the frame's ``meta``, ``expected`` = the building's lamp modulation
   dicts), on every frame whose lamp is wholly in view (``truth.features[]``):

   * decode rate: the decoded signal identifies the true lamp (ITF: same code; PWM: the
     registered lamp nearest in frequency within the service's 3 % and 0.1 duty tolerances);
     *wrong*: a signal was decoded but names another lamp or none;
   * centre accuracy: |ellipse centre - truth ellipse centre| and |beacon - truth beacon_px|
     (median, 90th percentile, max, px);
   * beacon recall: beacon reported / beacon wholly in view; *false beacons*: a beacon
     reported for a lamp without one in view (cheng2024: a PWM lamp without beacon), or one
     more than 3 px from the truth.

2. **Frame path vs feature path** through the whole service, in-process: an app from
   ``server.app.create_app(Settings(database_url="sqlite:///<tmp>", admin_key=...,
   seed_demo=False))`` on a migrated SQLite database, the scenario set up through the API
   (building, levels, lamps, camera, and for chen2024 ``POST /v1/calibrations`` with
   ``scenario.json``'s ``calibration`` references), then per pose: the frame to
   ``POST /v1/locate/frame`` (``meta`` = the truth line's ``meta`` with ``"algorithm":
   "all"``) and the truth line's ``request`` (the renderer's ideal features plus the
   simulator's measurement noise, ``"algorithm": "all"``) to ``POST /v1/locate``. Per
   algorithm: estimates made by each path, and the mean / median 3-D position error of each
   path over the poses where both made one, with the ratio frame / feature (target: the frame
   path's mean within 15 % of the feature path's, i.e. ratio <= 1.15).

Also printed: the vision-only median time per frame (wall clock, this machine).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
import time
import warnings
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from client.sim.dataset import simulate  # noqa: E402
from server.vision.decode import decode_grey  # noqa: E402
from server.vision.pipeline import extract_lamps  # noqa: E402
from server.vision.stripes import ItfSignal, PwmSignal  # noqa: E402

SCENARIOS = ("chen2024", "cheng2024")
ADMIN_KEY = "frame-accuracy-admin-key-0123456789"
PWM_FREQ_TOL = 0.03  # Settings.pwm_frequency_tolerance_rel
PWM_DUTY_TOL = 0.1  # Settings.pwm_duty_tolerance
BEACON_MATCH_PX = 3.0


# ----------------------------------------------------------------------------- data


def dataset(name: str, base: Path, seed: int, frames: int) -> Path:
    out = base / f"{name}-seed{seed}-n{frames}"
    if not (out / "truth.jsonl").exists():
        simulate(name, out, seed=seed, frames=True, limit=frames)
    return out


def lines(root: Path) -> list[dict[str, Any]]:
    return [json.loads(x) for x in (root / "truth.jsonl").read_text().splitlines() if x.strip()]


def identify(signal: Any, lamps: list[dict[str, Any]]) -> str | None:
    """The registered lamp a decoded signal names (the service's rule), or None."""
    if isinstance(signal, ItfSignal):
        ids = [lp["lamp_id"] for lp in lamps if lp["modulation"].get("code") == signal.code]
        return ids[0] if len(ids) == 1 else None
    if isinstance(signal, PwmSignal):
        cands = []
        for lp in lamps:
            m = lp["modulation"]
            if m.get("scheme") != "pwm":
                continue
            df = abs(signal.frequency_hz / float(m["frequency_hz"]) - 1.0)
            if df <= PWM_FREQ_TOL and abs(signal.duty - float(m.get("duty", 0.5))) <= PWM_DUTY_TOL:
                cands.append((df, lp["lamp_id"]))
        return min(cands)[1] if len(cands) == 1 else None
    return None


def _stats(xs: list[float]) -> str:
    if not xs:
        return "n/a"
    a = np.asarray(xs)
    return (
        f"median {np.median(a):.3f}  p90 {np.percentile(a, 90):.3f}  max {a.max():.3f} px"
        f"  (n={a.size})"
    )


# ----------------------------------------------------------------------------- vision


def vision_figures(root: Path) -> dict[str, Any]:
    sc = json.loads((root / "scenario.json").read_text())
    cam = sc["camera"]
    lamps = sc["lamps"]
    expected = [lp["modulation"] for lp in lamps]  # what the frame service passes
    out: dict[str, Any] = defaultdict(int)
    centre, beacon, times = [], [], []
    for line in lines(root):
        if not line.get("file"):
            continue
        grey = decode_grey((root / line["file"]).read_bytes())
        t0 = time.perf_counter()
        found = extract_lamps(
            grey,
            row_time_s=cam["row_time_s"],
            exposure_s=cam.get("exposure_s"),
            rolling_axis=line["meta"].get("rolling_axis"),
            expected=expected,
        )
        times.append(time.perf_counter() - t0)
        used: set[int] = set()
        for tf in line["truth"]["features"]:
            out["lamps_in_view"] += 1
            has_beacon = "beacon_px" in tf
            out["beacons_in_view"] += has_beacon
            tc = tf["ellipse"]["center_px"]
            cands = [lp for lp in found.lamps if lp.ellipse is not None]
            lp = min(cands, key=lambda c: math.dist(c.center_px, tc), default=None)
            if lp is None or math.dist(lp.center_px, tc) > 0.25 * tf["ellipse"]["minor_px"]:
                out["lamp_missed"] += 1
                continue
            used.add(id(lp))
            centre.append(math.dist(lp.ellipse.center, tc))
            if lp.signal is not None:
                got = identify(lp.signal, lamps)
                if got == tf["lamp_id"]:
                    out["decoded"] += 1
                else:
                    out["wrong"] += 1
            if has_beacon and lp.beacon_px is not None:
                d = math.dist(lp.beacon_px, tf["beacon_px"])
                if d <= BEACON_MATCH_PX:
                    out["beacon_found"] += 1
                    beacon.append(d)
                else:
                    out["false_beacons"] += 1
            elif lp.beacon_px is not None:
                out["false_beacons"] += 1
        out["false_beacons"] += sum(
            1 for lp in found.lamps if id(lp) not in used and lp.beacon_px is not None
        )
    out["centre"] = centre
    out["beacon"] = beacon
    out["ms"] = 1e3 * statistics.median(times) if times else float("nan")
    return dict(out)


# ----------------------------------------------------------------------------- service


def _position_error(pos: dict[str, float], truth: dict[str, float]) -> float:
    return math.dist([pos[k] for k in "xyz"], [truth[k] for k in "xyz"])


def _per_algorithm(resp: dict[str, Any], truth: dict[str, float]) -> dict[str, float]:
    out: dict[str, float] = {}
    for est in resp.get("estimates") or []:
        if est.get("position") is not None:
            out.setdefault(est["algorithm"], _position_error(est["position"], truth))
    return out


def service_figures(root: Path, db_dir: Path) -> dict[str, Any]:
    with warnings.catch_warnings():  # starlette's note about its httpx test transport
        warnings.simplefilter("ignore")
        from fastapi.testclient import TestClient

    from server.app import create_app
    from server.db.migrate import upgrade
    from server.db.session import make_engine
    from server.settings import Settings

    sc = json.loads((root / "scenario.json").read_text())
    url = f"sqlite:///{db_dir / (sc['name'] + '.sqlite3')}"
    engine = make_engine(url)
    upgrade(engine)
    engine.dispose()
    settings = Settings(
        database_url=url, admin_key=ADMIN_KEY, seed_demo=False, rate_limit_enabled=False
    )
    frame_err: dict[str, dict[int, float]] = defaultdict(dict)
    feat_err: dict[str, dict[int, float]] = defaultdict(dict)
    failures = {"frame": 0, "feature": 0}
    with TestClient(create_app(settings), raise_server_exceptions=False) as client:
        client.headers["X-API-Key"] = ADMIN_KEY
        bid = sc["building"]["building_id"]

        def ok(r, what: str) -> None:
            if r.status_code >= 300:
                raise SystemExit(f"{what}: {r.status_code} {r.text}")

        ok(client.post("/v1/buildings", json=sc["building"]), "building")
        for level in sc["levels"]:
            ok(client.post(f"/v1/buildings/{bid}/levels", json=level), "level")
        for lamp in sc["lamps"]:
            ok(client.post(f"/v1/buildings/{bid}/lamps", json=lamp), "lamp")
        ok(client.post("/v1/cameras", json=sc["camera"]), "camera")
        if sc.get("calibration"):
            cal = sc["calibration"]
            body = {
                "building_id": bid,
                "lamp_id": cal["lamp_id"],
                "camera_id": sc["camera"]["camera_id"],
                "references": cal["references"],
            }
            ok(client.post("/v1/calibrations", json=body), "calibration")
        for i, line in enumerate(lines(root)):
            truth = line["truth"]["position"]
            meta = {**line["meta"], "algorithm": "all"}
            data = (root / line["file"]).read_bytes()
            r = client.post(
                "/v1/locate/frame",
                files={"image": ("frame.jpg", data, "image/jpeg")},
                data={"meta": json.dumps(meta)},
            )
            if r.status_code == 200:
                for alg, e in _per_algorithm(r.json(), truth).items():
                    frame_err[alg][i] = e
            else:
                failures["frame"] += 1
            r = client.post("/v1/locate", json={**line["request"], "algorithm": "all"})
            if r.status_code == 200:
                for alg, e in _per_algorithm(r.json(), truth).items():
                    feat_err[alg][i] = e
            else:
                failures["feature"] += 1
    return {"frame": frame_err, "feature": feat_err, "failures": failures, "n": i + 1}


# ----------------------------------------------------------------------------- main


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=100, help="poses per scenario (limit)")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--data", type=Path, default=None, help="keep/reuse data sets here")
    ap.add_argument("--no-service", action="store_true", help="vision figures only")
    args = ap.parse_args()

    with tempfile.TemporaryDirectory(prefix="frame-accuracy-") as tmp:
        base = args.data or Path(tmp)
        base.mkdir(parents=True, exist_ok=True)
        roots = {name: dataset(name, base, args.seed, args.frames) for name in SCENARIOS}
        print(f"frame accuracy, seed {args.seed}, {args.frames} poses per scenario\n")
        vis = {name: vision_figures(roots[name]) for name in SCENARIOS}
        print("== vision (decode_grey + extract_lamps as the frame service calls them)")
        for name in SCENARIOS:
            v = vis[name]
            n = v.get("lamps_in_view", 0)
            nb = v.get("beacons_in_view", 0)
            print(f"-- {name}: {n} lamps wholly in view; extract_lamps median {v['ms']:.1f} ms")
            print(
                f"   decode rate   {v.get('decoded', 0)}/{n} = "
                f"{100.0 * v.get('decoded', 0) / max(n, 1):.1f} %   wrong identities "
                f"{v.get('wrong', 0)}   lamps missed {v.get('lamp_missed', 0)}"
            )
            print(f"   |ellipse centre - truth|  {_stats(v['centre'])}")
            if nb:
                print(f"   |beacon - truth|          {_stats(v['beacon'])}")
                print(
                    f"   beacon recall {v.get('beacon_found', 0)}/{nb} = "
                    f"{100.0 * v.get('beacon_found', 0) / nb:.1f} %"
                )
            print(f"   false beacons {v.get('false_beacons', 0)}")
        if args.no_service:
            return
        print("\n== frame path (POST /v1/locate/frame) vs feature path (POST /v1/locate)")
        print("   3-D position error over the poses where both paths made that estimate")
        for name in SCENARIOS:
            s = service_figures(roots[name], Path(tmp))
            print(
                f"-- {name}: {s['n']} poses; requests failed: frame {s['failures']['frame']}, "
                f"feature {s['failures']['feature']}"
            )
            print(
                f"   {'algorithm':<18}{'n frame':>8}{'n feat':>8}{'n both':>8}"
                f"{'feat mean':>11}{'frame mean':>12}{'ratio':>7}{'feat med':>10}{'frame med':>11}"
            )
            for alg in sorted(set(s["frame"]) | set(s["feature"])):
                fr, fe = s["frame"].get(alg, {}), s["feature"].get(alg, {})
                both = sorted(set(fr) & set(fe))
                if both:
                    m_fe = statistics.fmean(fe[i] for i in both) * 100
                    m_fr = statistics.fmean(fr[i] for i in both) * 100
                    d_fe = statistics.median(fe[i] for i in both) * 100
                    d_fr = statistics.median(fr[i] for i in both) * 100
                    cols = (
                        f"{m_fe:>9.2f}cm{m_fr:>10.2f}cm{m_fr / m_fe:>7.2f}"
                        f"{d_fe:>8.2f}cm{d_fr:>9.2f}cm"
                    )
                else:
                    cols = f"{'-':>11}{'-':>12}{'-':>7}{'-':>10}{'-':>11}"
                print(f"   {alg:<18}{len(fr):>8}{len(fe):>8}{len(both):>8}{cols}")


if __name__ == "__main__":
    main()
