"""multi-lamp solve: this tree against the last single-file ``multi.py``, side by side in one run.

A script, not a test: ``.venv/bin/python tests/benchmarks/bench_multi.py [--scenes N] [--repeat K]``
(docs/algorithms.md#multi-lamp-solver-structure). Three solvers on the same inputs, calls
interleaved so machine load hits them alike:

* ``before``: ``server/positioning/multi.py`` as of the commit before the package replaced it
  (read with ``git show``; ``--baseline REV`` picks another revision holding that file);
* ``all``: this tree's :func:`server.positioning.multi.multi_lamp` (the default);
* ``plausible``: the same with ``starts="plausible"``.

Inputs: the features the frame path hands to the solver on the real Luxapose frames (captured
from ``POST /v1/locate/frame`` on an in-process SQLite app; skipped when the data set is
missing), and seeded rendered scenes under the Luxapose rig's ceiling with 0.5 px noise. Per
scene set: median and p90 time per call, the ratio to ``before``, position error (mean, p90,
max) and the share of scenes whose horizontal error is within the stated 95 % radius. A last
table compares this package's Levenberg-Marquardt with scipy's ``least_squares`` on the same
residuals and Jacobian from the same closed-form start.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from types import ModuleType

import numpy as np

# One BLAS thread (before numpy loads): process time then counts only the solve's own work.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from scipy.optimize import least_squares  # noqa: E402

from server.positioning import (  # noqa: E402
    CameraIntrinsics,
    InputSigmas,
    Lamp,
    disc_ellipse,
    horizontal_radius,
    project_point,
)
from server.positioning import multi as current  # noqa: E402
from server.positioning.multi import model, residuals, solve, start  # noqa: E402
from server.positioning.rotations import rotvec_to_R  # noqa: E402
from server.positioning.types import Observation  # noqa: E402
from tests.realdata import data_set  # noqa: E402

LUX_XY = [(-0.3556, -0.3683), (0.3556, -0.3683), (0.3556, 0.3683), (-0.3556, 0.3683), (0.0, 0.0)]
LUX_Z = 2.46
CAM = CameraIntrinsics(4000, 3000, 2800.0, 2800.0, 1999.5, 1499.5)
SIG = InputSigmas(pixel_px=0.5, axis_px=0.5)

Call = tuple[tuple, dict]  # positional and keyword arguments of one multi_lamp call


def load_baseline(rev: str | None) -> tuple[ModuleType, str]:
    """The single-file solver at ``rev`` (default: the parent of the commit that removed it)."""
    if rev is None:
        out = subprocess.run(
            ["git", "rev-list", "-1", "HEAD", "--", "server/positioning/multi.py"],
            cwd=ROOT, capture_output=True, text=True, check=True,
        )  # fmt: skip
        rev = out.stdout.strip() + "^"
    src = subprocess.run(
        ["git", "show", f"{rev}:server/positioning/multi.py"],
        cwd=ROOT, capture_output=True, text=True, check=True,
    ).stdout  # fmt: skip
    path = Path(tempfile.mkdtemp()) / "multi_before.py"
    path.write_text(src)
    name = "server.positioning._multi_before"  # inside the package: its relative imports resolve
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod, rev


# ------------------------------------------------------------------------------ inputs


def real_frame_calls() -> dict[str, list[Call]]:
    """Every multi_lamp call the frame path makes per real frame, with its exact arguments."""
    folder = data_set("luxapose")
    if not (folder / "rig.json").exists():
        return {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from fastapi.testclient import TestClient

    import server.services.association as association
    from server.app import create_app
    from server.db.migrate import upgrade
    from server.db.session import make_engine
    from server.settings import Settings

    calls: list[Call] = []
    solver = association.multi_lamp

    def record(*args, **kwargs):
        calls.append((args, kwargs))
        return solver(*args, **kwargs)

    url = f"sqlite:///{Path(tempfile.mkdtemp()) / 'bench-multi.sqlite3'}"
    engine = make_engine(url)
    upgrade(engine)
    engine.dispose()
    key = "bench-multi-admin-key-0123456789abcdef"
    settings = Settings(database_url=url, admin_key=key, seed_demo=False, rate_limit_enabled=False)
    rig = json.loads((folder / "rig.json").read_text())
    camera = json.loads((folder / "camera.json").read_text())
    bid = rig["building_id"]
    out: dict[str, list[Call]] = {}
    association.multi_lamp = record
    try:
        with TestClient(create_app(settings)) as client:
            client.headers["X-API-Key"] = key
            client.post("/v1/buildings", json={"building_id": bid, "name": "Luxapose rig"})
            client.post(f"/v1/buildings/{bid}/levels", json={"ordinal": 0, "short_name": "G"})
            for lamp in rig["lamps"]:
                client.post(f"/v1/buildings/{bid}/lamps", json={**lamp, "level": 0})
            client.post("/v1/cameras", json=camera)
            meta = json.dumps({"building_id": bid, "camera_id": camera["camera_id"]})
            for path in sorted(folder.glob("*.jpg")):
                calls.clear()
                files = {"image": (path.name, path.read_bytes(), "image/jpeg")}
                r = client.post("/v1/locate/frame", files=files, data={"meta": meta})
                if r.status_code != 200:
                    raise SystemExit(f"{path.name}: {r.status_code} {r.text}")
                out[path.name] = list(calls)
    finally:
        association.multi_lamp = solver
    return out


def _look_up(C: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A phone below the ceiling: optical axis up, tilted up to 15 deg, any heading."""
    yaw = rng.uniform(-math.pi, math.pi)
    Rz = np.array(
        [[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]]
    )
    # R_wc's third column (the optical axis) is world +z before the tilt
    axis = rng.normal(0, 1, 2)
    axis *= rng.uniform(0.0, math.radians(15.0)) / max(float(np.linalg.norm(axis)), 1e-12)
    return rotvec_to_R(np.array([*axis, 0.0])) @ Rz


def rendered_scenes(n_lamps: int, outlines: bool, imu: bool, n: int, seed: int):
    """``n`` seeded scenes: (truth C, multi_lamp call) with every lamp in the image."""
    rng = np.random.default_rng(seed)
    lamps = [Lamp(np.array([x, y, LUX_Z]), 0.15) for x, y in LUX_XY]
    ids = [0, 1, 3, 2, 4][:n_lamps]
    out = []
    while len(out) < n:
        C = np.array([rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4), rng.uniform(0.9, 1.5)])
        R = _look_up(C, rng)
        pairs = []
        for i in ids:
            lp = lamps[i]
            uv = project_point(lp.position, C, R, CAM)
            if not (40 <= uv[0] <= CAM.width - 40 and 40 <= uv[1] <= CAM.height - 40):
                break
            e = disc_ellipse(lp.position, lp.normal, lp.diameter_m, C, R, CAM)
            noise = rng.normal(0, 0.5, 4)
            if outlines:
                e = replace(e, center=e.center + noise[:2], major_px=e.major_px + noise[2] * 0.5,
                            minor_px=e.minor_px + noise[3] * 0.5)  # fmt: skip
                pairs.append((Observation(center_px=e.center, ellipse=e), lp))
            else:
                pairs.append((Observation(center_px=uv + noise[:2]), lp))
        if len(pairs) < len(ids):
            continue
        R_imu = None
        if imu:
            tilt = np.array([*rng.normal(0, SIG.tilt_rad, 2), rng.normal(0, SIG.yaw_rad)])
            R_imu = rotvec_to_R(tilt) @ R
        out.append((C, ((pairs, CAM, R_imu), {"sigmas": SIG})))
    return out


# ------------------------------------------------------------------------------ timing


def _solvers(before: ModuleType) -> dict[str, Callable]:
    return {
        "before": before.multi_lamp,
        "all": current.multi_lamp,
        "plausible": lambda *a, **k: current.multi_lamp(*a, **k, starts="plausible"),
    }


def time_calls(solvers: dict[str, Callable], calls: list[Call], repeat: int) -> dict[str, list]:
    """Per call and solver: median process time (s) over ``repeat`` interleaved runs (robust
    to the other processes on a shared machine, unlike wall time), and the result."""
    out: dict[str, list] = {k: [] for k in solvers}
    for args, kwargs in calls:
        times: dict[str, list[float]] = {k: [] for k in solvers}
        results = {}
        for _ in range(repeat):
            for name, fn in solvers.items():
                t0 = time.process_time()
                results[name] = fn(*args, **kwargs)
                times[name].append(time.process_time() - t0)
        for name in solvers:
            out[name].append((statistics.median(times[name]), results[name]))
    return out


def _accuracy(truth: list[np.ndarray], results: list) -> str:
    err = [
        float(np.linalg.norm(r.position - C)) for C, r in zip(truth, results, strict=True) if r.ok
    ]
    inside = [
        math.hypot(*(r.position - C)[:2]) <= horizontal_radius(r.covariance)
        for C, r in zip(truth, results, strict=True)
        if r.ok and r.covariance is not None
    ]
    if not err:
        return "no fix"
    cover = f"{100 * np.mean(inside):5.1f} %" if inside else "   n/a"
    return (
        f"{1e3 * np.mean(err):7.1f} {1e3 * np.percentile(err, 90):7.1f} {1e3 * max(err):7.1f}"
        f"  {cover}  {len(err):3d}/{len(results)}"
    )


def rendered_table(solvers: dict[str, Callable], scenes: int, repeat: int) -> list[str]:
    sets = [
        ("3 centres, no IMU (exact)", 3, False, False),
        ("5 centres, no IMU", 5, False, False),
        ("5 outlines, no IMU", 5, True, False),
        ("3 outlines, IMU", 3, True, True),
        ("5 centres, IMU", 5, False, True),
    ]
    lines = [
        f"{'rendered scenes (seeded)':28s} {'solver':9s} {'med ms':>7s} {'p90 ms':>7s} "
        f"{'x before':>8s}  {'err mm: mean':>12s} {'p90':>7s} {'max':>7s}  in r95   fixes"
    ]
    for k, (label, n, outlines, imu) in enumerate(sets):
        data = rendered_scenes(n, outlines, imu, scenes, seed=2026 + k)
        truth = [C for C, _ in data]
        timed = time_calls(solvers, [c for _, c in data], repeat)
        base = statistics.median(t for t, _ in timed["before"])
        for name, rows in timed.items():
            ts = [t for t, _ in rows]
            med = statistics.median(ts)
            lines.append(
                f"{label:28s} {name:9s} {1e3 * med:7.2f} {1e3 * np.percentile(ts, 90):7.2f} "
                f"{base / med:7.2f}x  {_accuracy(truth, [r for _, r in rows])}"
            )
    return lines


def real_table(solvers: dict[str, Callable], repeat: int) -> list[str]:
    frames = real_frame_calls()
    if not frames:
        return [f"real frames: data set missing at {data_set('luxapose')} (skipped)"]
    lines = [
        f"{'real frame (frame-path call)':34s} {'solver':9s} {'med ms':>7s} {'x before':>8s}"
        "  position (m)                moved vs before"
    ]
    for name, calls in frames.items():
        timed = time_calls(solvers, calls, repeat)
        for j in range(len(calls)):
            base_t, base_r = timed["before"][j]
            for solver, rows in timed.items():
                t, r = rows[j]
                moved = float(np.linalg.norm(r.position - base_r.position)) if r.ok else math.nan
                pos = np.array2string(r.position, precision=4) if r.ok else r.reason
                lines.append(
                    f"{name[:30] + f' #{j}':34s} {solver:9s} {1e3 * t:7.2f} {base_t / t:7.2f}x"
                    f"  {pos:28s} {moved:.4f}"
                )
    return lines


# ------------------------------------------------------------------------------ solver


def _scipy_refine(md: model.Model, C0: np.ndarray, R0: np.ndarray, method: str) -> float:
    """``least_squares`` on the same state, residuals and Jacobian; the final cost."""

    def state(x: np.ndarray):
        return C0 + x[:3], rotvec_to_R(x[3:6]) @ R0, x[6:].reshape(-1, 3)

    def fun(x: np.ndarray) -> np.ndarray:
        ev = residuals.evaluate(md, *state(x))
        return ev.r if ev is not None else np.full(md.n_rows, 1e6)

    def jac(x: np.ndarray) -> np.ndarray:
        ev = residuals.evaluate(md, *state(x))
        return ev.jacobian(md) if ev is not None else np.zeros((md.n_rows, 6 + 3 * md.n))

    res = least_squares(fun, np.zeros(6 + 3 * md.n), jac=jac, method=method, x_scale="jac")
    return float(2.0 * res.cost)


def solver_table(scenes: int, repeat: int) -> list[str]:
    """Own Levenberg-Marquardt against scipy's, from the same closed-form start."""
    lines = [
        f"{'refine from the closed-form start':28s} {'solver':14s} {'med ms':>7s} {'chi2 med':>9s}"
    ]
    for label, n, outlines, imu in (
        ("5 outlines, no IMU", 5, True, False),
        ("5 centres, IMU", 5, False, True),
    ):
        data = rendered_scenes(n, outlines, imu, scenes, seed=7)
        problems = []
        for _, ((pairs, cam, R_imu), kw) in data:
            md = model.build_model(pairs, range(len(pairs)), cam, R_imu, kw["sigmas"], True)
            if R_imu is not None:
                problems.append((md, start.start_imu(md, R_imu), R_imu))
            else:
                Rw, C = start.starts_p3p(md)[0]
                problems.append((md, C, Rw))
        runs: dict[str, Callable] = {
            "own LM": lambda md, C, R: solve.refine(md, C, R).cost,  # type: ignore[union-attr]
            "scipy lm": lambda md, C, R: _scipy_refine(md, C, R, "lm"),
            "scipy trf": lambda md, C, R: _scipy_refine(md, C, R, "trf"),
        }
        for name, fn in runs.items():
            ts, costs = [], []
            for md, C, R in problems:
                per = []
                for _ in range(repeat):
                    t0 = time.process_time()
                    cost = fn(md, C, R)
                    per.append(time.process_time() - t0)
                ts.append(statistics.median(per))
                costs.append(cost)
            lines.append(
                f"{label:28s} {name:14s} {1e3 * statistics.median(ts):7.2f} {statistics.median(costs):9.2f}"
            )
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=30, help="rendered scenes per set")
    ap.add_argument("--repeat", type=int, default=5, help="interleaved runs per call")
    ap.add_argument("--baseline", default=None, help="git revision holding multi.py")
    args = ap.parse_args()
    before, rev = load_baseline(args.baseline)
    solvers = _solvers(before)
    print(f"baseline: server/positioning/multi.py at {rev}; process time, median of {args.repeat}")
    print()
    for line in real_table(solvers, args.repeat):
        print(line)
    print()
    for line in rendered_table(solvers, args.scenes, args.repeat):
        print(line)
    print()
    for line in solver_table(min(args.scenes, 10), args.repeat):
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
