"""Reduced-scale lamp search against the full decode (issue 14): not a test, a script that
prints ratios measured side by side in one run.

The idea: libjpeg-turbo's scaled IDCT decodes a JPEG at 1/2, 1/4 or 1/8 of its size, and a
lamp is still a bright spot at 1/8. Find the candidates on such a decode, then read full
resolution only inside their windows (a cropped decode), instead of decoding the whole frame.

What this machine offers: ``simplejpeg`` (wheels bundle libjpeg-turbo, already a dependency)
decodes at a reduced scale (``min_height``/``min_width``) but has no cropped decode; PyTurboJPEG needs the
system ``libturbojpeg`` library, which is not installed (and would be a system dependency of
the server). A cropped decode still entropy-decodes every scan up to its last row (Huffman
data cannot be skipped without restart markers); only the IDCT and output outside the window
are saved. Its cost is therefore at least that of a 1/8 decode of the rows it spans, which is
almost all entropy decoding. So, per frame, in CPU time (``time.thread_time``), interleaved:

* ``imdecode``: ``cv2.imdecode(buf, IMREAD_GRAYSCALE)``, the floor the targets divide by;
* ``full``: :func:`server.vision.decode.decode_grey`, today's decode (TurboJPEG, full size);
* ``1/2``, ``1/4``, ``1/8``: ``simplejpeg`` grey at that scale;
* ``roi full`` / ``roi 1/8``: :func:`server.vision.roi.find_rois` on the full frame (strided
  sample) and on the 1/8 decode (every pixel, stride 2 at most);

then the two reduced-scale plans against ``full``:

* ``1/8 + full``: candidates on a 1/8 decode, then a full decode (what simplejpeg allows);
* ``1/8 + crop >=``: candidates on a 1/8 decode, then a cropped decode of the candidate
  windows' rows, bounded below by the 1/8 decode's time times the fraction of rows the
  windows reach down to (a lower bound of what PyTurboJPEG could do).

It also checks that the 1/8 search finds the full-resolution search's candidates (every full
ROI overlaps one found at 1/8, scaled back).

Frames: the real 33 MP Luxapose frames, and rendered ``chen2024`` (13 MP), ``building``
(12 MP) and ``cheng2024`` (2 MP) frames (``client.sim.dataset.simulate``), kept in ``--data``
as ``tests/benchmarks/bench_endpoint.py`` keeps them.

Run: ``.venv/bin/python tests/benchmarks/bench_reduced_decode.py [--repeat 5] [--frames 3]
[--data /tmp/onelamp-bench-frames]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import simplejpeg

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from server.vision.decode import decode_grey  # noqa: E402
from server.vision.roi import Roi, find_rois  # noqa: E402
from tests.realdata import data_set  # noqa: E402

GROUPS = ("real", "chen2024", "building", "cheng2024")


def frames(base: Path, seed: int, n: int) -> list[tuple[str, str, bytes]]:
    """(group, name, bytes) for every frame of every group."""
    from client.sim.dataset import load_dataset, simulate

    out: list[tuple[str, str, bytes]] = []
    lux = data_set("luxapose")
    out += [("real", p.name, p.read_bytes()) for p in sorted(lux.glob("*.jpg"))]
    for group in GROUPS[1:]:
        folder = base / f"{group}-seed{seed}-n{n}"
        if not (folder / "truth.jsonl").exists():
            simulate(group, folder, seed, limit=n)
        ds = load_dataset(folder)
        out += [
            (group, f"{group}/{f.frame_id}", f.path.read_bytes())
            for f in ds.frames
            if f.path is not None
        ]
    return out


def cpu_ms(fn: Callable[[], Any]) -> tuple[float, Any]:
    t0 = time.thread_time()
    value = fn()
    return (time.thread_time() - t0) * 1e3, value


def scaled(data: bytes, factor: int) -> np.ndarray:
    """A grey decode at 1/``factor`` through libjpeg-turbo's scaled IDCT. simplejpeg picks the
    smallest scale at least ``min_height`` x ``min_width`` (``min_factor`` alone keeps 1/1)."""
    h, w = simplejpeg.decode_jpeg_header(data)[:2]
    grey = simplejpeg.decode_jpeg(
        data,
        colorspace="GRAY",
        strict=False,
        min_height=-(-h // factor),
        min_width=-(-w // factor),
    )
    assert grey.shape[0] == -(-h // factor), (grey.shape, h, factor)
    return grey.reshape(grey.shape[:2])


def covered(full: tuple[Roi, ...], small: tuple[Roi, ...], factor: int) -> bool:
    """Whether every full-resolution ROI overlaps an ROI of the reduced search, scaled up."""

    def overlaps(a: Roi, b: Roi) -> bool:
        return (
            a.u0 < b.u1 * factor
            and b.u0 * factor < a.u1
            and a.v0 < b.v1 * factor
            and b.v0 * factor < a.v1
        )

    return all(any(overlaps(a, b) for b in small) for a in full)


def measure(data: bytes, repeat: int) -> dict[str, Any]:
    buf = np.frombuffer(data, np.uint8)
    times: dict[str, list[float]] = {}
    result: dict[str, Any] = {}
    for i in range(repeat + 1):  # the first is a warm-up
        row: dict[str, float] = {}
        row["imdecode"], _ = cpu_ms(lambda: cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE))
        row["full"], grey = cpu_ms(lambda: decode_grey(data))
        for f in (2, 4, 8):
            row[f"1/{f}"], small = cpu_ms(lambda f=f: scaled(data, f))
        row["roi full"], search_full = cpu_ms(lambda g=grey: find_rois(g))
        row["roi 1/8"], search_small = cpu_ms(lambda s=small: find_rois(s, stride=2))
        if i == 0:
            h = grey.shape[0]
            bottom = max((r.v1 for r in search_full.rois), default=0)
            result["rows_frac"] = bottom / h
            result["covered"] = covered(search_full.rois, search_small.rois, 8)
            result["rois"] = (len(search_full.rois), len(search_small.rois))
            result["size"] = f"{grey.shape[1]}x{grey.shape[0]}"
            continue
        for k, v in row.items():
            times.setdefault(k, []).append(v)
    med = {k: statistics.median(v) for k, v in times.items()}
    med["1/8 + full"] = med["1/8"] + med["roi 1/8"] + med["full"]
    med["1/8 + crop >="] = med["1/8"] + med["roi 1/8"] + med["1/8"] * result["rows_frac"]
    med["today"] = med["full"] + med["roi full"]
    result["ms"] = med
    return result


COLUMNS = ("imdecode", "full", "1/2", "1/4", "1/8", "roi full", "roi 1/8")
PLANS = ("today", "1/8 + full", "1/8 + crop >=")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--frames", type=int, default=3, help="rendered frames per group")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--data", type=Path, help="keep rendered frames here (reused)")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    base = args.data or Path(tempfile.mkdtemp(prefix="onelamp-reduced-"))
    base.mkdir(parents=True, exist_ok=True)
    rows = [(g, n, measure(d, args.repeat)) for g, n, d in frames(base, args.seed, args.frames)]
    print(f"\nCPU ms per frame (median of {args.repeat}); plans / imdecode in brackets")
    head = f"{'frame':34} {'size':>10} " + " ".join(f"{c:>8}" for c in COLUMNS)
    print(head + " | " + " ".join(f"{p:>18}" for p in PLANS) + " | found")
    ratios: dict[str, dict[str, list[float]]] = {}
    for group, name, r in rows:
        ms = r["ms"]
        cells = " ".join(f"{ms[c]:8.1f}" for c in COLUMNS)
        plans = " ".join(f"{ms[p]:8.1f} ({ms[p] / ms['imdecode']:5.2f}x)" for p in PLANS)
        found = f"{r['rois'][0]}/{r['rois'][1]} {'ok' if r['covered'] else 'MISSED'}"
        print(f"{name[:34]:34} {r['size']:>10} {cells} | {plans} | {found}")
        for p in PLANS:
            ratios.setdefault(group, {}).setdefault(p, []).append(ms[p] / ms["today"])
    print("\nMedian per group of plan / today (decode + candidate search as today):")
    for group, by_plan in ratios.items():
        print(
            f"  {group:10} "
            + "  ".join(f"{p}: {statistics.median(v):.2f}" for p, v in by_plan.items())
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
