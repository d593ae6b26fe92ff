"""``onelamp eval``: replay a data set against a server and report the errors.

``client/cli.py`` calls :func:`register`; heavy imports (numpy, matplotlib, the data-set
reader) happen only when the command runs.

Examples::

    onelamp eval data/chen2024 --server http://127.0.0.1:8000 --key $KEY --setup
    onelamp eval data/cheng2024 --mode best --algorithm ellipse-pinhole --concurrency 16
    onelamp eval data/chen2024 --executor process --workers 2        # offline mode
    onelamp eval data/chen2024 --executor dask:tcp://10.0.0.5:8786   # a Dask cluster
"""

from __future__ import annotations

import math
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from client._extras import require_extra

if TYPE_CHECKING:
    from rich.console import Console

    from client.evaluate.records import FrameResult
    from client.evaluate.report import Report

__all__ = ["eval_command", "register"]


class ModeChoice(StrEnum):
    """``--mode``: one pass per mode; ``both`` runs paper then best, reported side by side."""

    paper = "paper"
    best = "best"
    both = "both"


class CalibrationChoice(StrEnum):
    """``--calibration``: which Chen calibration the server holds during a pass (with --setup)."""

    auto = "auto"
    once = "once"
    per_condition = "per-condition"


class PathChoice(StrEnum):
    """``--path``: which locate endpoint the frames go to."""

    features = "features"
    frame = "frame"


def _modes(choice: ModeChoice) -> tuple[str, ...]:
    return ("paper", "best") if choice is ModeChoice.both else (choice.value,)


def _server_and_key(
    ctx: typer.Context, server: str | None, key: str | None
) -> tuple[str, str | None]:
    """This command's ``--server``/``--key``, else the global options' values."""
    from client.cli import DEFAULT_SERVER_URL, normalize_server_url

    # Duck-typed, not find_object(CliState): under `python -m client.cli` the root callback's
    # CliState is __main__.CliState, a different class from client.cli.CliState.
    state = ctx.find_root().obj
    url = normalize_server_url(server or getattr(state, "server_url", None) or DEFAULT_SERVER_URL)
    return url, key if key is not None else getattr(state, "api_key", None)


def _summary_table(report: Report, console: Console) -> None:
    from rich.table import Table

    table = Table(title="all frames (cm; H = horizontal)")
    for column in ("algorithm", "mode", "fixes", "H mean", "H p90", "H max", "3-D mean", "in 95 %"):
        table.add_column(column)

    def fmt(value: float) -> str:
        return "–" if not math.isfinite(value) else f"{value:.2f}"

    for row in report.rows:
        if row.grouping:
            continue
        s = row.stats
        share = s.coverage.fraction
        table.add_row(
            row.algorithm,
            row.mode,
            f"{s.fixes}/{s.frames}",
            fmt(s.horizontal.mean_cm),
            fmt(s.horizontal.p90_cm),
            fmt(s.horizontal.max_cm),
            fmt(s.spatial.mean_cm),
            "–" if not math.isfinite(share) else f"{100 * share:.1f} %",
        )
    console.print(table)


def eval_command(
    ctx: typer.Context,
    dataset: Annotated[
        Path,
        typer.Argument(exists=True, file_okay=False, help="Data-set directory (truth.jsonl)."),
    ],
    server: Annotated[
        str | None, typer.Option("--server", help="Server URL (default: the global --server).")
    ] = None,
    key: Annotated[
        str | None, typer.Option("--key", help="API key (default: the global --key).")
    ] = None,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Output directory (default: DATASET/eval).")
    ] = None,
    path: Annotated[
        PathChoice,
        typer.Option(help="features: POST /v1/locate; frame: POST /v1/locate/frame."),
    ] = PathChoice.features,
    algorithm: Annotated[
        str, typer.Option(help="'all' (every algorithm, and the chosen one as auto) or a name.")
    ] = "all",
    mode: Annotated[
        ModeChoice, typer.Option(help="paper, best, or both (two passes side by side).")
    ] = ModeChoice.both,
    setup: Annotated[
        bool,
        typer.Option(
            "--setup/--no-setup",
            help="First create or update the building, lamps, camera and calibration "
            "(needs a survey or admin key).",
        ),
    ] = False,
    calibration: Annotated[
        CalibrationChoice,
        typer.Option(
            help="With --setup: per-condition posts each test plane's own calibration before "
            "its frames (the paper's protocol); once keeps the scenario's single calibration "
            "(a deployment); auto = per-condition in paper mode, once in best mode."
        ),
    ] = CalibrationChoice.auto,
    concurrency: Annotated[
        int | None,
        typer.Option(
            min=1,
            help="Requests in flight (default: --path frame sends as many as the server's "
            "frame pool runs at once, as GET /v1/ping says; features 8).",
        ),
    ] = None,
    executor: Annotated[
        str | None,
        typer.Option(
            help="Offline mode: map shards over thread, process, dask or dask:ADDRESS "
            "(dask needs the optional 'dask' extra)."
        ),
    ] = None,
    workers: Annotated[int | None, typer.Option(min=1, help="Executor workers.")] = None,
    shard_size: Annotated[int, typer.Option(min=1, help="Frames per executor job.")] = 32,
    limit: Annotated[int | None, typer.Option(min=1, help="Only the first N frames.")] = None,
    restart: Annotated[
        bool, typer.Option("--restart", help="Discard earlier results instead of resuming.")
    ] = False,
    figures: Annotated[bool, typer.Option("--figures/--no-figures", help="Draw PNGs.")] = True,
    report_only: Annotated[
        bool, typer.Option("--report-only", help="Send nothing; rebuild the report.")
    ] = False,
    timeout: Annotated[float, typer.Option(min=0.1, help="Seconds per request.")] = 60.0,
    retries: Annotated[
        int, typer.Option(min=1, help="Retries of a request answered 429/503 or not reached.")
    ] = 8,
    progress: Annotated[
        bool, typer.Option("--progress/--no-progress", help="Show a progress bar.")
    ] = True,
    publish: Annotated[
        str | None,
        typer.Option(
            "--publish",
            metavar="BUILDING",
            help="Then publish report.json and the results to the server for BUILDING's "
            "console (needs a survey or admin key).",
        ),
    ] = None,
    publish_name: Annotated[
        str | None,
        typer.Option(help="The published report's name (default: the data set's)."),
    ] = None,
) -> None:
    """Send every frame of DATASET to the server; write results.jsonl, report.md/json, PNGs.

    Resumable: results are appended to OUT/results.jsonl as they arrive, and a new run skips
    the frames already there (use --restart to start over).
    """
    require_extra("lab", "onelamp eval")
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        ProgressColumn,
        TaskProgressColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )
    from rich.text import Text

    from client import OneLampClient
    from client.cli import CliState, report_error
    from client.errors import OneLampError
    from client.evaluate.pipeline import EvalConfig, evaluate
    from client.evaluate.runner import ClientSpec, EvaluationError

    class RateColumn(ProgressColumn):
        """Requests per second, from rich's moving window of completions."""

        def render(self, task: Any) -> Text:
            speed = task.finished_speed or task.speed
            return Text("– req/s" if speed is None else f"{speed:.1f} req/s", style="cyan")

    url, api_key = _server_and_key(ctx, server, key)
    config = EvalConfig(
        dataset=dataset,
        client=ClientSpec(url, api_key, timeout=timeout, max_retries=retries),
        out=out,
        path=path.value,
        algorithm=algorithm,
        modes=_modes(mode),
        concurrency=concurrency,
        executor=executor,
        workers=workers,
        shard_size=shard_size,
        limit=limit,
        setup=setup,
        calibration=calibration.value,
        restart=restart,
        figures=figures,
        send=not report_only,
    )
    console = Console(stderr=True, highlight=False)
    bar = Progress(
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TaskProgressColumn(),
        RateColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        TimeElapsedColumn(),
        console=console,
        disable=not progress or report_only,
    )
    state: dict[str, Any] = {"task": None, "failed": 0, "logged": 0}

    def on_plan(todo: int, done: int, resolved: int) -> None:
        chosen = "" if concurrency is not None else ", the server's frame pool"
        if path.value != "frame":
            chosen = ""
        where = "offline, " + executor if executor else f"concurrency {resolved}{chosen}"
        console.print(
            f"{dataset}: {todo} requests to send ({where}), {done} already in "
            f"{config.out_dir / 'results.jsonl'}",
            markup=False,
        )
        state["task"] = bar.add_task("eval", total=todo)

    def on_result(result: FrameResult) -> None:
        state["logged"] += 1
        if not result.ok:
            state["failed"] += 1
        description = f"eval {result.mode}" + (
            f" [red]{state['failed']} failed[/red]" if state["failed"] else ""
        )
        bar.update(state["task"], advance=1, description=description)

    def on_setup(report: Any) -> None:
        console.print(f"set-up: {report.summary()}", markup=False)

    try:
        with bar:
            outcome = evaluate(config, on_plan=on_plan, on_result=on_result, on_setup=on_setup)
    except KeyboardInterrupt:
        console.print(
            f"interrupted: {state['logged']} results of this run are saved in "
            f"{config.out_dir / 'results.jsonl'}; run the same command again to resume.",
            markup=False,
        )
        raise typer.Exit(130) from None
    except EvaluationError as error:
        console.print(f"error: {error}", markup=False)
        raise typer.Exit(1) from error
    except OneLampError as error:
        report_error(error, CliState(url, api_key, OneLampClient))
        raise typer.Exit(1) from error

    s = outcome.summary
    if not report_only:
        rate = f", {s.rate:.1f} requests/s" if s.sent and math.isfinite(s.rate) else ""
        unsent = f", {s.unsendable} of them with no lamp in view, not sent" if s.unsendable else ""
        console.print(
            f"sent {s.sent} ({s.ok} ok, {s.failed} failed{unsent}) in {s.seconds:.1f} s{rate}; "
            f"skipped {s.skipped} already done",
            markup=False,
        )
        if s.retries:
            reasons = ", ".join(f"{n} × {why}" for why, n in sorted(s.retries.items()))
            console.print(
                f"retried {sum(s.retries.values())} requests ({reasons})"
                + (
                    "; lower --concurrency or add server workers"
                    if any(why.startswith("503") for why in s.retries)
                    else ""
                ),
                markup=False,
            )
    _summary_table(outcome.report, Console(highlight=False))
    for file in outcome.files:
        typer.echo(str(file))
    if publish:
        _publish(outcome.out, publish, publish_name, url, api_key, timeout, console)


def _publish(
    out: Path,
    building_id: str,
    name: str | None,
    url: str,
    api_key: str | None,
    timeout: float,
    console: Console,
) -> None:
    from client import OneLampClient
    from client.cli import CliState, report_error
    from client.errors import OneLampError
    from client.evaluate.publish import publish_report

    try:
        with OneLampClient(url, api_key, timeout=timeout) as client:
            done = publish_report(client, building_id, out, name)
    except OneLampError as error:
        report_error(error, CliState(url, api_key, OneLampClient))
        raise typer.Exit(1) from error
    console.print(
        f"published report {done['report_id']} of building {building_id} "
        f"({done['result_count']} results, {done['bytes']} bytes): "
        f"{url}/console#/report",
        markup=False,
    )


class AreaChoice(StrEnum):
    """``--area`` of ``eval-walk``: the ``building`` scenario's corridor or office."""

    corridor = "corridor"
    office = "office"


def eval_walk_command(
    ctx: typer.Context,
    seeds: Annotated[
        list[int] | None, typer.Option("--seed", help="Walk seed (repeat for several; default 1).")
    ] = None,
    duration: Annotated[float, typer.Option(min=5.0, max=3600.0, help="Walk length, s.")] = 240.0,
    area: Annotated[AreaChoice, typer.Option(help="Where the walk goes.")] = AreaChoice.corridor,
    misid: Annotated[
        float,
        typer.Option(min=0.0, max=1.0, help="Share of lamp observations naming a wrong lamp."),
    ] = 0.0,
    building: Annotated[str, typer.Option(help="Building id on the server.")] = "walk",
    server: Annotated[
        str | None, typer.Option("--server", help="Server URL (default: the global --server).")
    ] = None,
    key: Annotated[
        str | None, typer.Option("--key", help="API key (default: the global --key).")
    ] = None,
    setup: Annotated[
        bool,
        typer.Option(
            "--setup/--no-setup",
            help="First create the building, level, lamps and camera (a survey or admin key).",
        ),
    ] = False,
    walks: Annotated[
        list[Path] | None,
        typer.Option(
            "--walk",
            help="Replay a walk written by `onelamp simulate-walk` instead of simulating "
            "(repeat for several; --seed, --duration, --area and --misid are then the file's).",
        ),
    ] = None,
) -> None:
    """Simulate walks (or read saved ones) and replay them through the tracks API: trajectory
    error of the filter, the smoother and two baselines
    (docs/tracking.md#evaluation-through-the-api)."""
    import json
    from dataclasses import replace

    from client import OneLampClient
    from client.evaluate.tracks import replay_walk, setup_walk, summarize_walks
    from client.sim.walk import Walk, WalkConfig, load_walk, simulate_walk

    url, api_key = _server_and_key(ctx, server, key)
    factory = getattr(ctx.find_root().obj, "client_factory", OneLampClient)
    config = replace(WalkConfig(), duration_s=duration, area=area.value, misid_rate=misid)
    sources: list[tuple[str, Any]] = (
        [(str(p), p) for p in walks] if walks else [(f"seed {s}", s) for s in seeds or [1]]
    )
    runs = []
    with factory(url, api_key) as onelamp:
        for name, source in sources:
            try:
                walk: Walk = (
                    load_walk(source) if isinstance(source, Path) else simulate_walk(config, source)
                )
            except ValueError as exc:
                raise typer.BadParameter(str(exc), param_hint="--walk") from exc
            if setup:
                setup_walk(onelamp, walk, building)
            runs.append(replay_walk(onelamp, walk, building))
            typer.echo(
                f"{name}: {runs[-1].t.size} epochs scored, lamps seen "
                f"{walk.seen_fraction:.1%} of the time, {runs[-1].lamps_used} lamp observations "
                f"used, {runs[-1].lamps_rejected} not"
            )
    if not any(r.t.size for r in runs):
        typer.echo("No epoch could be scored: no lamp was fixed on any walk.", err=True)
        raise typer.Exit(1)
    table = summarize_walks([r for r in runs if r.t.size])
    typer.echo(f"{'method':16s} {'mean m':>8s} {'p90 m':>8s} {'max m':>8s} {'<=0.5 m':>8s} cover95")
    for method, row in table.items():
        cover = f"{row['coverage_95']:7.1%}" if "coverage_95" in row else "      -"
        typer.echo(
            f"{method:16s} {row['mean']:8.3f} {row['p90']:8.3f} {row['max']:8.3f} "
            f"{row['within_0.5m']:8.1%} {cover}"
        )
    origin: dict[str, Any] = (
        {"walks": [str(p) for p in walks]} if walks else {"seeds": seeds or [1], "area": area.value}
    )
    typer.echo(json.dumps({**origin, "methods": table}))


def register(app: typer.Typer) -> None:
    """Add the ``eval`` and ``eval-walk`` commands to ``app``."""
    app.command("eval")(eval_command)
    app.command("eval-walk")(eval_walk_command)
