"""``onelamp simulate``: the simulator's command, registered on the client's Typer app.

``client/cli.py`` calls :func:`register`; ``python -m client.sim.cli`` runs the command on its
own. Heavy imports (numpy, OpenCV) happen only when the command runs, so registering it costs
nothing at CLI start-up.
"""

from __future__ import annotations

from pathlib import Path

import typer

from client._extras import require_extra

__all__ = ["main", "register"]

_SCENARIOS = ("chen2024", "cheng2024", "hou2016", "building")


def simulate_command(
    scenario: str = typer.Argument(..., help=f"Scenario: {', '.join(_SCENARIOS)}."),
    out: Path = typer.Option(..., "--out", "-o", help="Output data-set directory."),
    seed: int = typer.Option(0, "--seed", help="Seed of every random draw."),
    frames: bool = typer.Option(
        True,
        "--frames/--no-frames",
        help="Render images into frames/ (the feature path does "
        "not need them; 12 MP frames take time and disk).",
    ),
    jpeg_quality: int = typer.Option(90, "--jpeg-quality", min=1, max=100, help="JPEG quality."),
    image_format: str = typer.Option("jpg", "--format", help="Image format: jpg or png."),
    limit: int | None = typer.Option(
        None,
        "--limit",
        min=1,
        help="Write only the first N poses (the same ones a full run starts with).",
    ),
    force: bool = typer.Option(False, "--force", help="Overwrite an existing data set in --out."),
) -> None:
    """Simulate a scenario into a data set (scenario.json, truth.jsonl, frames/)."""
    require_extra("lab", "onelamp simulate")
    if scenario not in _SCENARIOS:
        raise typer.BadParameter(
            f"unknown scenario {scenario!r}; choose from {', '.join(_SCENARIOS)}",
            param_hint="SCENARIO",
        )
    if image_format not in ("jpg", "jpeg", "png"):
        raise typer.BadParameter("format must be jpg or png", param_hint="--format")
    if (out / "truth.jsonl").exists() and not force:
        raise typer.BadParameter(
            f"{out} already holds a data set (use --force to overwrite)", param_hint="--out"
        )

    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    from client.sim.dataset import simulate

    console = Console(stderr=True)
    fmt = "png" if image_format == "png" else "jpg"
    with Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console,
        transient=True,
    ) as bar:
        task = bar.add_task(f"simulating {scenario}", total=None)

        def progress(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        summary = simulate(
            scenario,
            out,
            seed,
            frames=frames,
            image_format=fmt,  # type: ignore[arg-type]
            jpeg_quality=jpeg_quality,
            limit=limit,
            progress=progress,
        )
    per = (summary.render_seconds / summary.images) if summary.images else 0.0
    console.print(
        f"[bold]{scenario}[/bold]: {summary.frames} frames, {summary.images} images "
        f"-> {summary.path} in {summary.seconds:.1f} s"
        + (f" ({per * 1000:.0f} ms per image)" if summary.images else "")
    )


def register(app: typer.Typer) -> None:
    """Add the ``simulate`` command to ``app``."""
    app.command("simulate")(simulate_command)


def main() -> None:
    """Run ``simulate`` as a stand-alone program."""
    app = typer.Typer(add_completion=False, help="OneLamp simulator")
    register(app)

    @app.callback()
    def _root() -> None:
        """OneLamp simulator."""

    app()


if __name__ == "__main__":
    main()
