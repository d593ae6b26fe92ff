"""Aggregate logged results into ``report.json`` and ``report.md``.

Rows are per grouping of the frames' conditions (everything; each condition key alone; all
keys together), per group (``height_m=2.0``), per mode and per algorithm. ``auto`` is the
answer's top-level position (what a phone gets); the other rows are the answer's
``estimates[]`` under ``"algorithm": "all"``. An algorithm shows up in a mode when it gave at
least one position, or failed at least once, in that mode.

A frame without a position from an algorithm counts once under a reason: the request's
problem type (``insufficient-inputs``, ``no-fix``, ``undecodable-frame``, ``rate-limited``,
``transport-error``, …; ``no-observations`` for a frame with no lamp in view, not sent),
``failed: <why>`` when the algorithm ran and failed, or ``no-estimate`` when the answer simply
had none for it (its inputs were absent).

Which error the paper's figures are compared with is ``paper.error`` when the scenario says,
else horizontal when every request gave ``receiver_height_m`` (the paper fixed the plane, as
Chen et al. do) and 3-D otherwise (Cheng et al. and Hou et al. report Euclidean 3-D errors).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from client.evaluate.records import AUTO, FrameResult
from client.evaluate.stats import PERCENTILE_METHOD, GroupStats, summarize

__all__ = [
    "ALGORITHM_ORDER",
    "Report",
    "ReportRow",
    "build_report",
    "condition_key",
    "groupings",
    "render_markdown",
    "write_report",
]

#: Display order of the algorithms; others follow alphabetically.
ALGORITHM_ORDER = (AUTO, "conic-pose", "beacon-linear", "ellipse-pinhole", "rss-aoa")
MODE_ORDER = ("paper", "best")
PAPER_FIGURES = ("mean_cm", "median_cm", "p90_cm", "p95_cm", "max_cm", "min_cm")
_REASON_CHARS = 80


def condition_key(condition: Mapping[str, Any], keys: Sequence[str]) -> str:
    """``"k1=v1,k2=v2"`` over ``keys`` in the order given, ``"all"`` for none.

    The same spelling as the simulator's ``condition_key`` and the keys of ``scenario.json``'s
    ``paper.conditions`` (``"height_m=2.0"``).
    """
    parts = [f"{k}={condition[k]}" for k in keys if k in condition]
    return ",".join(parts) if parts else "all"


def groupings(conditions: Iterable[Mapping[str, Any]]) -> list[tuple[str, ...]]:
    """The groupings a report has: all frames, each condition key alone, all keys together."""
    keys = sorted({k for c in conditions for k in c})
    out: list[tuple[str, ...]] = [()]
    out += [(k,) for k in keys]
    if len(keys) > 1:
        out.append(tuple(keys))
    return out


def _sort_value(value: Any) -> tuple[int, float, str]:
    if isinstance(value, int | float) and not isinstance(value, bool):
        return (0, float(value), "")
    return (1, 0.0, str(value))


def _algorithm_rank(name: str) -> tuple[int, str]:
    return (ALGORITHM_ORDER.index(name), "") if name in ALGORITHM_ORDER else (99, name)


def _mode_rank(mode: str) -> tuple[int, str]:
    return (MODE_ORDER.index(mode), "") if mode in MODE_ORDER else (99, mode)


@dataclass(frozen=True)
class ReportRow:
    """One algorithm in one mode over one group of frames.

    Attributes
    ----------
    grouping : tuple of str
        The condition keys grouped by (empty: all frames).
    group : str
        The group's key, e.g. ``"height_m=2.0"`` (``"all"`` for every frame).
    algorithm, mode : str
    stats : GroupStats
    paper : Mapping or None
        The paper's figures for this group (``mean_cm``, ``p90_cm``, ``max_cm``, …).
    """

    grouping: tuple[str, ...]
    group: str
    algorithm: str
    mode: str
    stats: GroupStats
    paper: Mapping[str, float] | None = None

    def to_json(self) -> dict[str, Any]:
        """JSON object."""
        return {
            "grouping": list(self.grouping),
            "group": self.group,
            "algorithm": self.algorithm,
            "mode": self.mode,
            **self.stats.to_json(),
            "paper": dict(self.paper) if self.paper else None,
        }


@dataclass(frozen=True)
class Report:
    """A whole evaluation report.

    Attributes
    ----------
    meta : Mapping
        Data set, server, run settings, definitions.
    rows : tuple of ReportRow
    problems : Mapping
        Per mode: failed requests by problem type.
    timing : Mapping
        Per mode: server-side ``timing_ms.total`` and client round trip (median, p95), ms.
    paper : Mapping or None
        The scenario's ``paper`` block (reference, algorithm, figures).
    paper_error : {"horizontal", "3d"}
        Which of our errors the paper's figures are set beside.
    """

    meta: Mapping[str, Any]
    rows: tuple[ReportRow, ...]
    problems: Mapping[str, Mapping[str, int]] = field(default_factory=dict)
    timing: Mapping[str, Mapping[str, float | None]] = field(default_factory=dict)
    paper: Mapping[str, Any] | None = None
    paper_error: str = "horizontal"

    def row(
        self, algorithm: str, mode: str, group: str = "all", grouping: tuple[str, ...] | None = None
    ) -> ReportRow:
        """The row of ``algorithm`` in ``mode`` for ``group`` (KeyError when absent)."""
        for r in self.rows:
            if (
                r.algorithm == algorithm
                and r.mode == mode
                and r.group == group
                and (grouping is None or r.grouping == grouping)
            ):
                return r
        raise KeyError((algorithm, mode, group))

    def to_json(self) -> dict[str, Any]:
        """JSON object (``report.json``)."""
        return {
            "meta": dict(self.meta),
            "paper": dict(self.paper) if self.paper else None,
            "paper_error": self.paper_error,
            "problems": {m: dict(p) for m, p in self.problems.items()},
            "timing_ms": {m: dict(t) for m, t in self.timing.items()},
            "rows": [r.to_json() for r in self.rows],
        }


def _failure_reason(result: FrameResult, algorithm: str) -> str:
    if not result.ok:
        return result.problem or "error"
    for name, reason in result.failed:
        if name == algorithm:
            return f"failed: {reason[:_REASON_CHARS]}"
    return "no-estimate"


def _stats_of(results: Sequence[FrameResult], algorithm: str) -> GroupStats:
    horizontal: list[float] = []
    spatial: list[float] = []
    radius: list[float] = []
    failures: dict[str, int] = {}
    for result in results:
        estimate = result.estimate(algorithm)
        if estimate is None:
            reason = _failure_reason(result, algorithm)
            failures[reason] = failures.get(reason, 0) + 1
            continue
        horizontal.append(estimate.error_h_m)
        spatial.append(estimate.error_3d_m)
        radius.append(estimate.radius_m)
    return summarize(horizontal, spatial, radius, frames=len(results), failures=failures)


def _algorithms(results: Sequence[FrameResult]) -> list[str]:
    names: set[str] = set()
    for result in results:
        names.update(e.algorithm for e in result.estimates)
        names.update(name for name, _ in result.failed)
    return sorted(names, key=_algorithm_rank)


def _percentiles_ms(values: Sequence[float]) -> dict[str, float | None]:
    finite = np.asarray([v for v in values if math.isfinite(v)], dtype=float)
    if finite.size == 0:
        return {"median": None, "p95": None}
    p50, p95 = np.percentile(finite, [50.0, 95.0], method=PERCENTILE_METHOD)
    return {"median": float(p50), "p95": float(p95)}


def paper_error_kind(paper: Mapping[str, Any] | None, fixed_plane: bool) -> str:
    """``"horizontal"`` or ``"3d"``: which of our errors the paper's figures compare with."""
    declared = (paper or {}).get("error")
    if declared in ("horizontal", "3d"):
        return str(declared)
    return "horizontal" if fixed_plane else "3d"


def build_report(
    results: Iterable[FrameResult],
    scenario: Mapping[str, Any] | None = None,
    *,
    meta: Mapping[str, Any] | None = None,
    fixed_plane: bool = False,
) -> Report:
    """Statistics of every grouping, group, mode and algorithm.

    Parameters
    ----------
    results : iterable of FrameResult
        One per (frame, mode): the latest of each key.
    scenario : mapping, optional
        ``scenario.json``, for the paper's figures.
    meta : mapping, optional
        Copied into the report (run settings).
    fixed_plane : bool
        Every request stated ``receiver_height_m`` (see :func:`paper_error_kind`).
    """
    results = list(results)
    paper = (scenario or {}).get("paper") or None
    paper_conditions: Mapping[str, Any] = (paper or {}).get("conditions") or {}
    by_mode: dict[str, list[FrameResult]] = {}
    for result in results:
        by_mode.setdefault(result.mode, []).append(result)
    modes = sorted(by_mode, key=_mode_rank)
    rows: list[ReportRow] = []
    for grouping in groupings(r.condition for r in results):
        groups: dict[str, list[FrameResult]] = {}
        values: dict[str, tuple[Any, ...]] = {}
        for result in results:
            key = condition_key(result.condition, grouping)
            groups.setdefault(key, []).append(result)
            values[key] = tuple(_sort_value(result.condition.get(k)) for k in grouping)
        for key in sorted(groups, key=lambda k: values[k]):
            figures = paper_conditions.get(key)
            for mode in modes:
                members = [r for r in groups[key] if r.mode == mode]
                if not members:
                    continue
                for algorithm in _algorithms(by_mode[mode]):
                    rows.append(
                        ReportRow(
                            grouping=grouping,
                            group=key,
                            algorithm=algorithm,
                            mode=mode,
                            stats=_stats_of(members, algorithm),
                            paper={k: v for k, v in figures.items() if k in PAPER_FIGURES}
                            if figures
                            else None,
                        )
                    )
    problems = {
        mode: dict(
            sorted(
                _count(r.problem or "error" for r in by_mode[mode] if not r.ok).items(),
                key=lambda item: (-item[1], item[0]),
            )
        )
        for mode in modes
    }
    timing = {
        mode: {
            **{f"server_{k}": v for k, v in _percentiles_ms([r.server_ms for r in rs]).items()},
            **{f"client_{k}": v for k, v in _percentiles_ms([r.elapsed_ms for r in rs]).items()},
        }
        for mode, rs in ((m, by_mode[m]) for m in modes)
    }
    full_meta = {
        "created_at": datetime.now(UTC).isoformat(timespec="seconds"),
        "frames": len({r.frame_id for r in results}),
        "results": len(results),
        "modes": modes,
        "definitions": {
            "units": "cm",
            "horizontal": "hypot(dx, dy) of the estimated vs the true camera optical centre",
            "3d": "Euclidean norm of (dx, dy, dz)",
            "percentiles": f"numpy.percentile(method={PERCENTILE_METHOD!r}) (Hyndman-Fan type 7)",
            "coverage_95": "fraction of fixes whose horizontal error <= their own stated "
            "accuracy.horizontal_m (95 % radius); fixes without one are left out",
            "fix_rate": "fixes / frames",
        },
        **dict(meta or {}),
    }
    return Report(
        meta=full_meta,
        rows=tuple(rows),
        problems=problems,
        timing=timing,
        paper=paper,
        paper_error=paper_error_kind(paper, fixed_plane),
    )


def _count(items: Iterable[str]) -> dict[str, int]:
    out: dict[str, int] = {}
    for item in items:
        out[item] = out.get(item, 0) + 1
    return out


# --- markdown ---------------------------------------------------------------------------------


def _fmt(value: float | None, digits: int = 2) -> str:
    if value is None or not math.isfinite(value):
        return "–"
    return f"{value:.{digits}f}"


def _pct(value: float | None) -> str:
    return "–" if value is None or not math.isfinite(value) else f"{100 * value:.1f} %"


def _failures_cell(failures: Mapping[str, int]) -> str:
    if not failures:
        return "0"
    return "; ".join(f"{reason} × {n}" for reason, n in sorted(failures.items()))


def _paper_cell(row: ReportRow, name: str) -> str:
    value = (row.paper or {}).get(name)
    return "" if value is None else _fmt(float(value))


def _table(rows: Sequence[ReportRow], paper_error: str, has_paper: bool) -> list[str]:
    ours = "H" if paper_error == "horizontal" else "3-D"
    horizontal = ["H mean", "H median", "H p90", "H p95", "H max"]
    spatial = ["3-D mean", "3-D p90", "3-D max"]
    paper = [f"paper mean ({ours})", f"paper p90 ({ours})", f"paper max ({ours})"]
    # The paper's columns go right after the block of ours they are compared with.
    blocks = [horizontal, paper, spatial] if ours == "H" else [horizontal, spatial, paper]
    header = ["algorithm", "mode", "fixes / frames"]
    for block in blocks:
        if block is not paper or has_paper:
            header += block
    header += ["in own 95 %", "no fix (why)"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        s = row.stats
        h, d = s.horizontal, s.spatial
        cells_of = {
            id(horizontal): [_fmt(v) for v in (h.mean_cm, h.median_cm, h.p90_cm, h.p95_cm)]
            + [_fmt(h.max_cm)],
            id(spatial): [_fmt(d.mean_cm), _fmt(d.p90_cm), _fmt(d.max_cm)],
            id(paper): [_paper_cell(row, n) for n in ("mean_cm", "p90_cm", "max_cm")],
        }
        cells = [f"`{row.algorithm}`", row.mode, f"{s.fixes} / {s.frames}"]
        for block in blocks:
            if block is not paper or has_paper:
                cells += cells_of[id(block)]
        cells += [_pct(s.coverage.fraction), _failures_cell(s.failures)]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def render_markdown(report: Report, figures: Sequence[str] = ()) -> str:
    """``report.md``: one table per group, the paper's figures in the same rows as ours."""
    meta = report.meta
    paper = report.paper or {}
    title = meta.get("dataset_name") or "data set"
    lines = [f"# OneLamp evaluation: {title}", ""]
    facts = [
        ("data set", meta.get("dataset")),
        ("seed", meta.get("seed")),
        ("server", meta.get("server")),
        ("path", meta.get("path")),
        ("algorithm requested", meta.get("algorithm")),
        ("modes", ", ".join(meta.get("modes") or [])),
        ("frames", meta.get("frames")),
        ("created", meta.get("created_at")),
    ]
    lines += [f"- {name}: {value}" for name, value in facts if value not in (None, "")]
    for mode, how in (meta.get("calibration") or {}).items():
        lines.append(f"- calibration ({mode}): {how}")
    for mode, how in (meta.get("rss_models") or {}).items():
        lines.append(f"- RSS models ({mode}): {how}")
    lines += [
        "",
        "Errors in **cm** between the estimated and the true camera optical centre: **H** = "
        "horizontal `hypot(dx, dy)`, **3-D** = `‖(dx, dy, dz)‖`. Median/p90/p95 are "
        f"`numpy.percentile(method={PERCENTILE_METHOD!r})` (linear interpolation, Hyndman-Fan "
        "type 7). *In own 95 %* = share of fixes whose horizontal error is within the "
        "radius the server stated for that fix (`accuracy.horizontal_m`). `auto` is the "
        "answer's top-level position; the other rows are its `estimates[]`.",
    ]
    if paper:
        figures_of = "horizontal" if report.paper_error == "horizontal" else "3-D"
        lines += [
            "",
            f"Paper: **{paper.get('reference', '?')}**, algorithm `{paper.get('algorithm', '?')}`;"
            f" its figures are set beside our {figures_of} errors in every row of the group"
            " they report.",
        ]
        if paper.get("note"):
            lines.append(f"Paper note: {paper['note']}.")
    seen: list[tuple[tuple[str, ...], str]] = []
    for row in report.rows:
        if (row.grouping, row.group) not in seen:
            seen.append((row.grouping, row.group))
    current: tuple[str, ...] | None = None
    for grouping, group in seen:
        if grouping != current:
            current = grouping
            name = "all frames" if not grouping else "by " + ", ".join(grouping)
            lines += ["", f"## {name}"]
        rows = [r for r in report.rows if r.grouping == grouping and r.group == group]
        has_paper = any(r.paper for r in rows)
        if grouping:
            lines += ["", f"### {group}"]
        lines += ["", *_table(rows, report.paper_error, has_paper)]
    if any(report.problems.values()):
        lines += ["", "## Failed requests by problem type", ""]
        lines += ["| mode | problem | count |", "|---|---|---|"]
        for mode, problems in report.problems.items():
            lines += [f"| {mode} | `{p}` | {n} |" for p, n in problems.items()]
    if report.timing:
        lines += ["", "## Timing (ms)", ""]
        lines += [
            "| mode | server median | server p95 | round trip median | round trip p95 |",
            "|---|---|---|---|---|",
        ]
        for mode, t in report.timing.items():
            cells = [t.get(k) for k in ("server_median", "server_p95")]
            cells += [t.get(k) for k in ("client_median", "client_p95")]
            lines.append(f"| {mode} | " + " | ".join(_fmt(c) for c in cells) + " |")
    if figures:
        lines += ["", "## Figures", ""]
        lines += [f"![{Path(f).stem}]({Path(f).name})" for f in figures]
    return "\n".join(lines) + "\n"


def write_report(
    report: Report, out: str | os.PathLike[str], figures: Sequence[str] = ()
) -> tuple[Path, Path]:
    """Write ``report.json`` and ``report.md`` into directory ``out``; returns their paths."""
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    json_path, md_path = root / "report.json", root / "report.md"
    payload = report.to_json()
    payload["figures"] = [Path(f).name for f in figures]
    json_path.write_text(json.dumps(payload, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    md_path.write_text(render_markdown(report, figures), encoding="utf-8")
    return json_path, md_path
