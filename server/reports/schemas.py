"""Request and response bodies of the evaluation-report routes (extends the contract of
docs/api.md#evaluation-reports).

The report itself is ``onelamp eval``'s ``report.json`` (client/evaluate/report.py), kept as
sent apart from the checks below; each result keeps only what the console draws from it (the
true position and every estimate's error), so a stored report cannot grow past what it shows.
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field

from server.api.schemas import Page, Request

__all__ = ["EvalReportIn", "EvalReportOut", "EvalReportSummary", "Page"]

Name = Annotated[str, Field(min_length=1, max_length=200)]
Label = Annotated[str, Field(min_length=1, max_length=200)]
Coordinate = Annotated[float, Field(ge=-1e5, le=1e5, allow_inf_nan=False)]
ErrorM = Annotated[float, Field(ge=0, le=1e6, allow_inf_nan=False)]


class ReportBody(BaseModel):
    """``report.json``: its ``rows`` (one per algorithm, mode and condition group) and
    ``meta`` are checked; the rest is the evaluator's and kept as sent."""

    model_config = ConfigDict(extra="allow", allow_inf_nan=False)

    meta: dict[str, Any] = Field(default_factory=dict)
    rows: Annotated[list[dict[str, Any]], Field(max_length=10_000)]


class EstimateIn(Request):
    model_config = ConfigDict(extra="ignore", allow_inf_nan=False, str_strip_whitespace=True)

    algorithm: Label
    position: Annotated[list[Coordinate | None], Field(min_length=2, max_length=3)] | None = None
    radius_m: ErrorM | None = None
    error_h_m: ErrorM | None = None
    error_3d_m: ErrorM | None = None


class ResultIn(Request):
    """One line of ``results.jsonl``: a frame's truth and each algorithm's estimate (other
    fields of the line are dropped)."""

    model_config = ConfigDict(extra="ignore", allow_inf_nan=False, str_strip_whitespace=True)

    frame_id: Label
    mode: Label
    algorithm: Label
    path: Annotated[str, Field(max_length=32)] = ""
    truth: Annotated[list[Coordinate | None], Field(min_length=2, max_length=3)]
    estimates: Annotated[list[EstimateIn], Field(max_length=64)] = Field(default_factory=list)


class EvalReportIn(Request):
    # Shown in the console's list; the data set's name when left out.
    name: Name | None = None
    report: ReportBody
    results: Annotated[list[ResultIn], Field(max_length=200_000)] = Field(default_factory=list)


class EvalReportSummary(BaseModel):
    report_id: str
    building_id: str
    name: str
    dataset: str | None
    modes: list[str]
    algorithms: list[str]
    # Rows of report.json and results kept (each a frame's truth and estimates).
    row_count: int
    result_count: int
    bytes: int
    created_at: datetime


class EvalReportOut(EvalReportSummary):
    # report.json as published, and the results the console draws (truth and errors).
    report: dict[str, Any]
    results: list[dict[str, Any]]
