"""The lamp list's server CPU (issue 15): this tree's ``GET /v1/buildings/{id}/lamps`` against
another tree's, side by side in one run. A script, not a test.

It starts one live server per tree (``tests/reliability/live.py``: ``python -m server serve``,
one uvicorn worker, SQLite), ``new`` (this checkout) and ``old`` (``--baseline``, default
``/work/main``), imports the same lamps into each (the console paint benchmark's 500, then 1,500
more: 2,000), and for each size reads the whole list the way the console does (pages of
``--limit``, 1,000 at most) ``--repeat`` times per round over a kept-alive connection, rounds
interleaved tree by tree. The server's CPU for a round is every thread's run time from
``/proc/<pid>/task/*/schedstat`` (nanoseconds) read before and after; the client's wall clock
beside it. Both trees' answers are compared byte for byte first.

Printed per size: the median over rounds of server CPU and wall per list read, old and new,
and old / new.

Run: ``.venv/bin/python tests/benchmarks/bench_lamp_list.py [--baseline /work/main]
[--rounds 7] [--repeat 10] [--limit 1000]``.
"""

from __future__ import annotations

import argparse
import contextlib
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from tests.benchmarks.bench_console_paint import LAMPS, MORE, seed
from tests.conftest import ADMIN_KEY
from tests.reliability.live import ROOT, Live, live_server


def server_cpu_ns(pid: int) -> int:
    """Run time of every live thread of ``pid`` (nanoseconds, /proc schedstat)."""
    total = 0
    for task in Path(f"/proc/{pid}/task").iterdir():
        with contextlib.suppress(FileNotFoundError):
            total += int((task / "schedstat").read_text().split()[0])
    return total


def read_list(client: httpx.Client, limit: int) -> list[bytes]:
    """The whole lamp list of building ``big``, page by page, as the answers' bodies."""
    bodies, offset = [], 0
    while True:
        r = client.get("/v1/buildings/big/lamps", params={"limit": limit, "offset": offset})
        r.raise_for_status()
        bodies.append(r.content)
        page = r.json()
        offset += len(page["items"])
        if offset >= page["total"] or not page["items"]:
            return bodies


def one_round(live: Live, client: httpx.Client, limit: int, repeat: int) -> tuple[float, float]:
    """Server CPU and client wall (ms) per whole-list read, over ``repeat`` reads."""
    cpu0, wall0 = server_cpu_ns(live.pid), time.perf_counter()
    for _ in range(repeat):
        read_list(client, limit)
    wall = (time.perf_counter() - wall0) * 1000 / repeat
    return (server_cpu_ns(live.pid) - cpu0) / 1e6 / repeat, wall


def measure(
    lives: dict[str, Live], clients: dict[str, httpx.Client], args: argparse.Namespace
) -> dict[str, dict[str, list[float]]]:
    out: dict[str, dict[str, list[float]]] = {n: {"cpu": [], "wall": []} for n in lives}
    for name in lives:
        one_round(lives[name], clients[name], args.limit, 2)  # warm-up
    for _ in range(args.rounds):
        for name, live in lives.items():
            cpu, wall = one_round(live, clients[name], args.limit, args.repeat)
            out[name]["cpu"].append(cpu)
            out[name]["wall"].append(wall)
    return out


def report(size: int, pages: int, nbytes: int, got: dict[str, dict[str, list[float]]]) -> None:
    med = {n: {k: statistics.median(v) for k, v in m.items()} for n, m in got.items()}
    print(f"\n{size} lamps ({pages} page(s), {nbytes / 1000:.0f} KB), per whole-list read:")
    for name, m in med.items():
        print(f"  {name:4s} server CPU {m['cpu']:7.2f} ms   wall {m['wall']:7.2f} ms")
    if "old" in med:
        print(
            f"  old / new: server CPU {med['old']['cpu'] / med['new']['cpu']:.2f}x, "
            f"wall {med['old']['wall'] / med['new']['wall']:.2f}x"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--baseline", type=Path, default=Path("/work/main"))
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--repeat", type=int, default=10)
    ap.add_argument("--limit", type=int, default=1000)
    args = ap.parse_args()
    trees = {"new": ROOT, "old": args.baseline.resolve()}
    with contextlib.ExitStack() as stack:
        lives = {
            name: stack.enter_context(live_server(Path(tempfile.mkdtemp()), root=root))
            for name, root in trees.items()
        }
        clients = {
            name: stack.enter_context(
                httpx.Client(base_url=live.url, headers={"X-API-Key": ADMIN_KEY}, timeout=60)
            )
            for name, live in lives.items()
        }
        for size, lamps in ((500, LAMPS), (2000, MORE)):
            for live in lives.values():
                seed(live, lamps, first=size == 500)
            answers = {n: read_list(c, args.limit) for n, c in clients.items()}
            # updated_at differs between the two databases: compare with it masked.
            same = len({_masked(b) for b in answers.values()}) == 1
            print(f"\n{size} lamps: answers identical (updated_at masked): {same}")
            got = measure(lives, clients, args)
            report(size, len(answers["new"]), sum(map(len, answers["new"])), got)


def _masked(bodies: list[bytes]) -> bytes:
    return re.sub(rb'"updated_at":"[^"]*"', b'"updated_at":""', b"".join(bodies))


if __name__ == "__main__":
    main()
