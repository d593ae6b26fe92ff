"""The whole evaluation: read a data set, (set it up,) send its frames, resume, report.

:func:`evaluate` is what ``onelamp eval`` runs; tests and notebooks call it directly.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from client.evaluate.records import FrameResult, FrameTask, ResultsLog, RunKey, latest
from client.evaluate.report import Report, build_report, write_report
from client.evaluate.runner import (
    DEFAULT_CONCURRENCY,
    NO_OBSERVATIONS,
    ClientSpec,
    EvaluationError,
    RunSummary,
    auto_concurrency,
    check_frame_route,
    check_reachable,
    make_executor,
    preflight,
    run_async,
    run_with_executor,
    validate_executor,
)
from client.evaluate.setup import SetupReport, calibrate, fit_rss_survey, setup_scenario

__all__ = [
    "EvalConfig",
    "EvalOutcome",
    "Phase",
    "TaskPlan",
    "build_tasks",
    "evaluate",
    "load",
    "plan_phases",
]

MODES = ("paper", "best")
PATHS = ("features", "frame")
CALIBRATION_POLICIES = ("auto", "once", "per-condition")
RESULTS_FILE = "results.jsonl"


@dataclass(frozen=True)
class EvalConfig:
    """What to evaluate and how.

    Attributes
    ----------
    dataset : Path
        Data-set directory (``scenario.json``, ``truth.jsonl``, ``frames/``).
    client : ClientSpec
        Server URL, key and retry settings.
    out : Path or None
        Output directory (default ``DATASET/eval``): ``results.jsonl``, reports, figures.
    path : {"features", "frame"}
        ``POST /v1/locate`` with the truth line's ``request``, or ``POST /v1/locate/frame`` with
        its image and ``meta``.
    algorithm : str
        ``"all"`` (every algorithm's estimate, plus the chosen one as ``auto``) or a name.
    modes : tuple of {"paper", "best"}
        One pass per mode.
    concurrency : int or None
        Requests in flight (asynchronous mode). None: the frame path sends as many as the
        server's frame pool runs at once (``GET /v1/ping``'s ``cpu_pools``, else
        :data:`~client.evaluate.runner.DEFAULT_FRAME_POOL`), the feature path
        :data:`~client.evaluate.runner.DEFAULT_CONCURRENCY`.
    executor : str or None
        ``"thread"``, ``"process"``, ``"dask"`` or ``"dask:ADDRESS"``: offline mode.
    workers : int or None
        Executor workers.
    shard_size : int
        Tasks per executor job.
    limit : int or None
        Only the first N frames.
    setup : bool
        Create or update the scenario's building, lamps, camera and calibration first.
    calibration : {"auto", "once", "per-condition"}
        With ``setup``: which Chen calibration the server holds while a pass runs.
        ``per-condition`` posts, before the frames of each condition the scenario lists a
        calibration for (``scenario.json`` ``calibrations[].condition``), that condition's
        calibration: the papers' protocol (Chen et al. calibrate on each test plane).
        ``once`` keeps the scenario's single ``calibration`` for every frame: how a service
        is deployed (``best`` mode then scales it with the height). ``auto``: per-condition
        in ``paper`` mode, once in ``best`` mode.
    restart : bool
        Discard earlier results instead of resuming.
    figures : bool
        Draw the PNG figures.
    send : bool
        False: only rebuild the report from ``results.jsonl``.
    """

    dataset: Path
    client: ClientSpec
    out: Path | None = None
    path: str = "features"
    algorithm: str = "all"
    modes: tuple[str, ...] = MODES
    concurrency: int | None = None
    executor: str | None = None
    workers: int | None = None
    shard_size: int = 32
    limit: int | None = None
    setup: bool = False
    calibration: str = "auto"
    restart: bool = False
    figures: bool = True
    send: bool = True

    @property
    def out_dir(self) -> Path:
        """Where results and reports go."""
        return self.out if self.out is not None else self.dataset / "eval"


@dataclass(frozen=True)
class TaskPlan:
    """The tasks of a configuration, and what could not become a task.

    Attributes
    ----------
    tasks : tuple of FrameTask
    frames : int
        Frames considered (after ``limit``).
    no_truth : tuple of str
        Frame ids without a true position (cannot be scored).
    no_input : tuple of str
        Frame ids without what the path needs (a request, or an image).
    fixed_plane : bool
        Every request stated ``receiver_height_m``.
    """

    tasks: tuple[FrameTask, ...]
    frames: int
    no_truth: tuple[str, ...] = ()
    no_input: tuple[str, ...] = ()
    fixed_plane: bool = False


@dataclass(frozen=True)
class EvalOutcome:
    """What :func:`evaluate` did and wrote."""

    out: Path
    report: Report
    summary: RunSummary
    plan: TaskPlan
    setup: SetupReport | None = None
    files: tuple[Path, ...] = field(default_factory=tuple)


def load(dataset: Path) -> Any:
    """Read a data set with the simulator's reader (simulated and captured data alike)."""
    from client.sim.dataset import load_dataset  # numpy/OpenCV: only when a data set is read

    return load_dataset(dataset)


def _truth_xyz(frame: Any) -> tuple[float, float, float] | None:
    position = (frame.truth or {}).get("position")
    if not position:
        return None
    z = position.get("z")
    return float(position["x"]), float(position["y"]), math.nan if z is None else float(z)


def build_tasks(
    frames: Sequence[Any],
    *,
    modes: Sequence[str] = MODES,
    algorithm: str = "all",
    path: str = "features",
    limit: int | None = None,
) -> TaskPlan:
    """One task per frame and mode, mode by mode.

    Parameters
    ----------
    frames : sequence of FrameRecord
        The data set's truth lines (anything with ``frame_id``, ``condition``, ``truth``,
        ``request``, ``meta`` and ``path``).
    modes, algorithm, path, limit
        As in :class:`EvalConfig`.
    """
    if path not in PATHS:
        raise EvaluationError(f"unknown path {path!r}: use features or frame")
    for mode in modes:
        if mode not in MODES:
            raise EvaluationError(f"unknown mode {mode!r}: use paper, best or both")
    chosen = list(frames if limit is None else frames[:limit])
    no_truth: list[str] = []
    no_input: list[str] = []
    usable: list[tuple[Any, tuple[float, float, float], dict[str, Any], str | None]] = []
    fixed_plane = bool(chosen)
    for frame in chosen:
        truth = _truth_xyz(frame)
        if truth is None:
            no_truth.append(frame.frame_id)
            continue
        if path == "features":
            if frame.request is None:
                no_input.append(frame.frame_id)
                continue
            body = frame.request_body()
            image = None
        else:
            if frame.path is None:
                no_input.append(frame.frame_id)
                continue
            body = frame.meta_body()
            body.pop("observations", None)
            image = str(frame.path)
        fixed_plane = fixed_plane and body.get("receiver_height_m") is not None
        usable.append((frame, truth, body, image))
    tasks = [
        FrameTask(
            frame_id=frame.frame_id,
            mode=mode,
            algorithm=algorithm,
            path=path,
            body={**body, "algorithm": algorithm, "mode": mode},
            truth=truth,
            condition=dict(frame.condition),
            image=image,
        )
        for mode in modes
        for frame, truth, body, image in usable
    ]
    return TaskPlan(tuple(tasks), len(chosen), tuple(no_truth), tuple(no_input), fixed_plane)


@dataclass(frozen=True)
class Phase:
    """Tasks that run under one calibration state of the server.

    Attributes
    ----------
    mode : str
    label : str
        ``"once"``, a condition key (``"height_m=1.5"``), or ``"as is"`` (no calibration
        posted: the server's state is used).
    calibration : Mapping or None
        ``{"lamp_id", "references"}`` to post before the tasks (None: post nothing).
    tasks : tuple of FrameTask
    fit_rss_survey : bool
        Fit the lamps' RSS models to ``scenario["rss_survey"]`` before the tasks (the first
        phase of best mode, with set-up).
    """

    mode: str
    label: str
    calibration: Mapping[str, Any] | None
    tasks: tuple[FrameTask, ...]
    fit_rss_survey: bool = False


def _calibration_policy(policy: str, mode: str) -> str:
    if policy not in CALIBRATION_POLICIES:
        raise EvaluationError(
            f"unknown calibration policy {policy!r}: use auto, once or per-condition"
        )
    if policy == "auto":
        return "per-condition" if mode == "paper" else "once"
    return policy


def _matches(condition: Mapping[str, Any], wanted: Mapping[str, Any]) -> bool:
    return bool(wanted) and all(condition.get(k) == v for k, v in wanted.items())


def plan_phases(
    tasks: Sequence[FrameTask],
    scenario: Mapping[str, Any],
    *,
    modes: Sequence[str],
    policy: str = "auto",
    setup: bool = True,
) -> list[Phase]:
    """Split the tasks into phases, each run after posting the calibration it needs.

    Without ``setup`` nothing is posted: one phase per mode, under the server's state. With it,
    a ``per-condition`` mode gets one phase per entry of ``scenario["calibrations"]`` (its
    frames are those whose condition matches the entry's ``condition``) and one more, under
    the scenario's single ``calibration``, for the frames no entry matches; and best mode's
    first phase fits the RSS models to ``scenario["rss_survey"]`` when there is one (paper
    mode keeps the models set up from ``scenario.json``, the papers' own, and runs first).
    """
    phases: list[Phase] = []
    default = scenario.get("calibration")
    per_condition: Sequence[Mapping[str, Any]] = scenario.get("calibrations") or []
    for mode in modes:
        members = [t for t in tasks if t.mode == mode]
        if not members:
            continue
        first = len(phases)
        _mode_phases(phases, mode, members, default, per_condition, policy, setup)
        if setup and mode == "best" and scenario.get("rss_survey"):
            phases[first] = replace(phases[first], fit_rss_survey=True)
    return phases


def _mode_phases(
    phases: list[Phase],
    mode: str,
    members: list[FrameTask],
    default: Mapping[str, Any] | None,
    per_condition: Sequence[Mapping[str, Any]],
    policy: str,
    setup: bool,
) -> None:
    """Append one mode's calibration phases to ``phases`` (see :func:`plan_phases`)."""
    if not setup or not default:
        phases.append(Phase(mode, "as is", None, tuple(members)))
        return
    if _calibration_policy(policy, mode) != "per-condition" or not per_condition:
        phases.append(Phase(mode, "once", default, tuple(members)))
        return
    rest = members
    for entry in per_condition:
        wanted = entry.get("condition") or {}
        chosen = [t for t in rest if _matches(t.condition, wanted)]
        rest = [t for t in rest if not _matches(t.condition, wanted)]
        if chosen:
            label = ",".join(f"{k}={v}" for k, v in wanted.items())
            phases.append(Phase(mode, label, entry, tuple(chosen)))
    if rest:
        phases.append(Phase(mode, "once", default, tuple(rest)))


def _references(calibration: Mapping[str, Any] | None) -> Any:
    if calibration is None:
        return None
    return (calibration.get("lamp_id"), calibration.get("references"))


def _run(
    config: EvalConfig,
    phases: Sequence[Phase],
    log: ResultsLog,
    scenario: Mapping[str, Any],
    on_result: Callable[[FrameResult], None] | None,
    posted: Any,
) -> Counter[str]:
    """Run the phases in order; each waits for the previous one's requests to finish.

    Returns the retries the asynchronous clients made, by reason (offline executors' clients
    run elsewhere and are not counted)."""
    retries: Counter[str] = Counter()
    handle = make_executor(config.executor, config.workers) if config.executor else None
    try:
        for phase in phases:
            if phase.calibration is not None and _references(phase.calibration) != posted:
                with config.client.sync() as client:
                    calibrate(
                        client,
                        str(scenario["building"]["building_id"]),
                        str(scenario["camera"]["camera_id"]),
                        phase.calibration,
                    )
                posted = _references(phase.calibration)
            if phase.fit_rss_survey:
                with config.client.sync() as client:
                    fit_rss_survey(client, scenario)
            if handle is not None:
                run_with_executor(
                    phase.tasks,
                    handle.executor,
                    config.client,
                    log,
                    shard_size=config.shard_size,
                    on_result=on_result,
                )
                continue

            async def main(tasks: Sequence[FrameTask] = phase.tasks) -> None:
                async with config.client.async_client() as client:
                    try:
                        await run_async(
                            tasks,
                            client,
                            log,
                            concurrency=config.concurrency or DEFAULT_CONCURRENCY,
                            on_result=on_result,
                        )
                    finally:
                        retries.update(client.retries)

            asyncio.run(main())
    finally:
        if handle is not None:
            handle.close()
    return retries


def _calibration_meta(config: EvalConfig, scenario: Mapping[str, Any]) -> dict[str, str]:
    """Per mode: which calibration the server held (for the report)."""
    if not config.setup:
        return {mode: "as set up on the server (no --setup)" for mode in config.modes}
    if not scenario.get("calibration"):
        return {mode: "none (the scenario has no calibration)" for mode in config.modes}
    out = {}
    for mode in config.modes:
        policy = _calibration_policy(config.calibration, mode)
        if policy == "per-condition" and scenario.get("calibrations"):
            conditions = [
                ",".join(f"{k}={v}" for k, v in (c.get("condition") or {}).items())
                for c in scenario["calibrations"]
            ]
            out[mode] = "per condition: " + "; ".join(conditions)
        else:
            out[mode] = "once: the scenario's calibration"
    return out


def _rss_model_meta(config: EvalConfig, scenario: Mapping[str, Any]) -> dict[str, str]:
    """Per mode: which RSS models the server held (for the report); empty without a survey."""
    survey = scenario.get("rss_survey") or {}
    if not survey:
        return {}
    if not config.setup:
        return {mode: "as set up on the server (no --setup)" for mode in config.modes}
    rows = ", ".join(f"{lamp_id} {len(r)}" for lamp_id, r in survey.items())
    how = {
        "paper": "scenario.json's (the paper's constants)",
        "best": f"fitted on the server to scenario.json's photodiode survey (rows: {rows})",
    }
    return {mode: how[mode] for mode in config.modes}


def evaluate(
    config: EvalConfig,
    *,
    on_plan: Callable[[int, int, int], None] | None = None,
    on_result: Callable[[FrameResult], None] | None = None,
    on_setup: Callable[[SetupReport], None] | None = None,
) -> EvalOutcome:
    """Run an evaluation and write ``results.jsonl``, ``report.json``, ``report.md``, figures.

    Parameters
    ----------
    config : EvalConfig
    on_plan : callable, optional
        Called as ``on_plan(to_send, already_done, concurrency)`` before the first request.
    on_result : callable, optional
        Called with every result as it is logged (progress bars).
    on_setup : callable, optional
        Called with the set-up report.

    Raises
    ------
    EvaluationError
        The data set or the server cannot be evaluated as asked (e.g. no frame route).
    OneLampError
        Set-up failed (e.g. a key without scope ``survey``).
    KeyboardInterrupt
        Propagated after the results logged so far are safe on disk.
    """
    validate_executor(config.executor)
    dataset = load(config.dataset)
    plan = build_tasks(
        dataset.frames,
        modes=config.modes,
        algorithm=config.algorithm,
        path=config.path,
        limit=config.limit,
    )
    if config.send and not plan.tasks:
        raise EvaluationError(
            f"{config.dataset}: nothing to send on the {config.path} path "
            f"({len(plan.no_input)} frames without "
            f"{'an image' if config.path == 'frame' else 'a request'}, "
            f"{len(plan.no_truth)} without a true position)"
        )
    out = config.out_dir
    log = ResultsLog(out / RESULTS_FILE)
    setup_report: SetupReport | None = None
    sent_before = time.perf_counter()
    todo: list[FrameTask] = []
    retries: Counter[str] = Counter()
    if config.send:
        check_reachable(config.client)
        with config.client.sync() as client:
            if config.path == "frame":
                check_frame_route(client)
            if config.concurrency is None and config.executor is None:
                config = replace(config, concurrency=auto_concurrency(client, config.path))
            if config.setup:
                setup_report = setup_scenario(client, dataset.scenario)
                if on_setup is not None:
                    on_setup(setup_report)
            if config.restart:  # only once the server proved usable: keep old results till then
                log.reset()
            done = log.done()
            todo = [t for t in plan.tasks if t.key not in done]
            preflight(client, todo)
        phases = plan_phases(
            todo,
            dataset.scenario,
            modes=config.modes,
            policy=config.calibration,
            setup=config.setup,
        )
        if on_plan is not None:
            on_plan(len(todo), len(plan.tasks) - len(todo), config.concurrency or 0)
        sent_before = time.perf_counter()
        posted = _references(dataset.scenario.get("calibration")) if setup_report else None
        try:
            retries = _run(config, phases, log, dataset.scenario, on_result, posted)
        finally:
            log.close()
    seconds = time.perf_counter() - sent_before
    wanted: set[RunKey] = {t.key for t in plan.tasks}
    results = [r for key, r in latest(log.results()).items() if key in wanted]
    sent_keys = {t.key for t in todo}
    sent_results = [r for r in results if r.key in sent_keys]
    summary = RunSummary(
        sent=len(todo),
        skipped=len(plan.tasks) - len(todo) if config.send else 0,
        ok=sum(1 for r in sent_results if r.ok),
        failed=sum(1 for r in sent_results if not r.ok),
        seconds=seconds,
        unsendable=sum(1 for r in sent_results if r.problem == NO_OBSERVATIONS),
        retries=dict(retries),
    )
    scenario: Mapping[str, Any] = dataset.scenario
    meta = {
        "dataset": str(config.dataset),
        "dataset_name": dataset.name,
        "seed": scenario.get("seed"),
        "server": config.client.base_url,
        "path": config.path,
        "algorithm": config.algorithm,
        "requested_modes": list(config.modes),
        "limit": config.limit,
        "calibration": _calibration_meta(config, dataset.scenario),
        "rss_models": _rss_model_meta(config, dataset.scenario),
        "frames_without_truth": len(plan.no_truth),
        "frames_without_input": len(plan.no_input),
        "last_run": summary.to_json(),
    }
    report = build_report(results, scenario, meta=meta, fixed_plane=plan.fixed_plane)
    figures: list[Path] = []
    if config.figures and results:
        from client.evaluate.figures import draw_figures  # matplotlib: only when drawing

        figures = draw_figures(results, out, paper=scenario.get("paper"))
    json_path, md_path = write_report(report, out, [str(f) for f in figures])
    return EvalOutcome(
        out=out,
        report=report,
        summary=summary,
        plan=plan,
        setup=setup_report,
        files=(log.path, json_path, md_path, *figures),
    )
