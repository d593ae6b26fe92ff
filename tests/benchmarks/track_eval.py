"""Tracking evaluation on simulated walks: the filter, its smoother and the two baselines.

A script, not a test::

    .venv/bin/python tests/benchmarks/track_eval.py --seeds 1 2 3 4 5 6 [--duration 240]
        [--area corridor|office] [--misid 0.02] [--plot runs/track.png] [--no-barometer]

Each seed simulates one walk (``client.sim.walk``: 0.8-1.5 m/s, turns, stops, the single-fix
nuisance, lamps seen ~20 % of the time) and runs it in 0.5 s epochs through
``server.positioning.tracking`` (``tests/tracking/walk_driver.py``). Scored at every epoch's end
from the first lamp on: horizontal error of the filtered state, of the RTS-smoothed trajectory,
of hold-last-fix (the last single-lamp ellipse-pinhole fix) and of dead reckoning alone from
the first fix (the same filter given no lamp after the first); the coverage of the stated 95 %
radius. The same walks are run again with ``--misid`` of the lamp observations naming a wrong
lamp (same noise, only the identities differ). Figures are pooled over the seeds.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from server.positioning.tracking import FilterConfig, MotionNoise
from tests.tracking.walk_driver import (
    Run,
    coverage,
    errors,
    nees,
    run_walk,
    simulate,
    stats,
)

METHODS = ("filtered", "smoothed", "hold_last", "dead_reckoning")


def _pooled(runs: list[Run]) -> dict[str, np.ndarray]:
    return {m: np.concatenate([errors(getattr(r, m), r.truth) for r in runs]) for m in METHODS}


def _coverage(runs: list[Run], which: str) -> float:
    hits = [
        coverage(getattr(r, which), getattr(r, f"{which}_cov"), r.truth) * r.t.size for r in runs
    ]
    return float(sum(hits) / sum(r.t.size for r in runs))


def _table(title: str, runs: list[Run]) -> dict[str, dict[str, float]]:
    pooled = _pooled(runs)
    out = {m: stats(e) for m, e in pooled.items()}
    print(f"\n{title}")
    print(f"{'method':16s} {'mean m':>8s} {'p90 m':>8s} {'max m':>8s} {'<=0.5 m':>8s}")
    for m in METHODS:
        s = out[m]
        print(f"{m:16s} {s['mean']:8.3f} {s['p90']:8.3f} {s['max']:8.3f} {s['within_0.5m']:8.1%}")
    print(f"95 % radius coverage: filtered {_coverage(runs, 'filtered'):.1%}, "
          f"smoothed {_coverage(runs, 'smoothed'):.1%}")  # fmt: skip
    e = np.concatenate([nees(r.filtered, r.filtered_cov, r.truth) for r in runs])
    print(f"filtered 2-D NEES: median {np.median(e):.2f} (chi2(2): 1.39), mean {e.mean():.2f} (2)")
    best = min(out["hold_last"]["p90"], out["dead_reckoning"]["p90"])
    print(f"better baseline p90 / filtered p90 = {best / out['filtered']['p90']:.1f}x, "
          f"/ smoothed p90 = {best / out['smoothed']['p90']:.1f}x")  # fmt: skip
    return out


def _plot(run: Run, walk_t: np.ndarray, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from server.positioning.uncertainty import horizontal_radius

    fig, ax = plt.subplots(figsize=(12, 3.2))
    r95 = np.array([horizontal_radius(c, 0.95) for c in run.filtered_cov])
    for p, r in zip(run.filtered[::2], r95[::2], strict=True):
        ax.add_patch(plt.Circle(tuple(p), r, color="tab:blue", alpha=0.06, lw=0))
    ax.plot(*run.truth.T, "k-", lw=1, label="truth")
    ax.plot(*run.filtered.T, "-", color="tab:blue", lw=0.8, label="filtered (95 % band shaded)")
    ax.plot(*run.smoothed.T, "-", color="tab:green", lw=0.8, label="smoothed")
    ax.plot(*run.hold_last.T, ":", color="tab:red", lw=0.8, label="hold last fix")
    ax.set_aspect("equal")
    ax.set_xlabel("x m")
    ax.set_ylabel("y m")
    ax.legend(loc="upper right", fontsize=7)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130, bbox_inches="tight")
    print(f"plot: {path}")


def _config(overrides: list[str]) -> FilterConfig:
    noise = MotionNoise()
    for item in overrides:
        name, value = item.split("=", 1)
        kind = type(getattr(noise, name))
        noise = replace(noise, **{name: kind(float(value))})
    return FilterConfig(noise=noise)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6])
    ap.add_argument("--duration", type=float, default=240.0)
    ap.add_argument("--area", choices=("corridor", "office"), default="corridor")
    ap.add_argument("--misid", type=float, default=0.02)
    ap.add_argument("--plot", type=Path, default=None)
    ap.add_argument(
        "--noise",
        nargs="*",
        default=[],
        metavar="NAME=VALUE",
        help="MotionNoise overrides for an experiment, e.g. transient_steps=2",
    )
    ap.add_argument(
        "--no-barometer", action="store_true", help="Leave the walks' barometer readings out."
    )
    args = ap.parse_args()
    config = _config(args.noise)
    baro = not args.no_barometer
    clean, wrong = [], []
    for seed in args.seeds:
        walk = simulate(seed, duration_s=args.duration, area=args.area)
        clean.append(run_walk(walk, config, barometer=baro))
        bad = simulate(seed, duration_s=args.duration, area=args.area, misid_rate=args.misid)
        wrong.append(run_walk(bad, config, barometer=baro))
        r, b = clean[-1], wrong[-1]
        print(f"seed {seed}: lamps seen {walk.seen_fraction:.1%} of the time, "
              f"{len(walk.frames)} lamp observations ({r.lamps_used} used, {r.lamps_rejected} "
              f"gated); misid run: {b.misidentified} wrong, {b.misidentified_rejected} of them "
              f"gated; filter CPU {r.cpu_ms_per_epoch:.2f} ms/epoch")  # fmt: skip
    a = _table(f"{args.area}, seeds {args.seeds}, {args.duration:g} s each", clean)
    b = _table(f"same walks, {args.misid:.0%} of lamp observations misidentified", wrong)
    for m in ("filtered", "smoothed"):
        change = b[m]["p90"] / a[m]["p90"] - 1.0
        print(f"misidentification changes the {m} p90 by {change:+.1%}")
    if args.plot is not None:
        _plot(clean[0], np.empty(0), args.plot)


if __name__ == "__main__":
    main()
