"""``onelamp simulate``: the simulator's command, registered on the client's Typer app.

``client/cli.py`` calls :func:`register`; ``python -m client.sim.cli`` runs the command on its
own. Heavy imports (numpy, OpenCV) happen only when the command runs, so registering it costs
nothing at CLI start-up.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Literal

import typer

from client._extras import require_extra

if TYPE_CHECKING:
    from client.sim.dataset import SimulationPlan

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

    from client.sim.dataset import plan_simulation, simulate

    console = Console(stderr=True)
    fmt: Literal["jpg", "png"] = "png" if image_format == "png" else "jpg"
    plan = plan_simulation(
        scenario, seed, frames=frames, image_format=fmt, jpeg_quality=jpeg_quality, limit=limit
    )
    console.print(_plan_line(scenario, plan, out), markup=False, highlight=False, soft_wrap=True)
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
            image_format=fmt,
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


def _plan_line(scenario: str, plan: SimulationPlan, out: Path) -> str:
    """What ``simulate`` is about to write, in one line (before it starts)."""
    size = f"about {plan.estimated_bytes / 1e6:.1f} MB"
    if not plan.images:
        return (
            f"{scenario}: writing {plan.frames} frames (features only, no images; {size}) to {out}"
        )
    return (
        f"{scenario}: writing {plan.frames} frames, {plan.images} images of "
        f"{plan.width}x{plan.height} ({size}) to {out}"
    )


def _parse_point(text: str) -> tuple[float, float, float]:
    try:
        x, y, z = (float(part) for part in text.split(","))
    except ValueError as exc:
        raise typer.BadParameter(
            f"expected X,Y,Z in metres, got {text!r}", param_hint="--at"
        ) from exc
    return x, y, z


def demo_frame_command(
    ctx: typer.Context,
    out: Path = typer.Option(Path("demo-frame.jpg"), "--out", "-o", help="Image file to write."),
    building: str = typer.Option("demo", "--building", help="Building whose lamps are drawn."),
    camera: str = typer.Option("demo-phone", "--camera", help="Camera profile that shoots it."),
    at: str = typer.Option("0.2,0.3,0.0", "--at", help="Camera position X,Y,Z, metres."),
    yaw: float = typer.Option(0.0, "--yaw", help="Camera yaw, degrees (level camera)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the noise and the lamps' phases."),
) -> None:
    """Render the frame a level phone would take in a building (by default the demo's), from
    the lamps and camera profile the server holds; upload it to /v1/locate/frame."""
    import numpy as np

    from client.cli import open_client
    from client.sim.geometry import Pose
    from client.sim.models import Camera, Lamp
    from client.sim.render import encode_image, render_frame

    position = _parse_point(at)
    with open_client(ctx) as onelamp:
        cam = Camera.from_body(onelamp.get_camera(camera).model_dump(mode="json"))
        lamps = [Lamp.from_body(x.model_dump(mode="json")) for x in onelamp.iter_lamps(building)]
    rng = np.random.default_rng(seed)
    phases = [float(t) for t in rng.uniform(0.0, 1.0, size=len(lamps))]
    frame = render_frame(cam, Pose.from_euler(position, yaw), lamps, rng=rng, t0_s=phases)
    if not frame.lamp_ids:
        raise typer.BadParameter(
            f"no lamp of {building!r} is in view from {at} (yaw {yaw:g})", param_hint="--at"
        )
    data = encode_image(frame.image, "png" if out.suffix.lower() == ".png" else "jpg")
    out.write_bytes(data)
    typer.echo(
        f"wrote {out} ({cam.width}x{cam.height}, {len(data) / 1e3:.0f} kB): "
        f"{', '.join(frame.lamp_ids)} seen by {camera} at ({at}) m, level, yaw {yaw:g}"
    )


def simulate_walk_command(
    out: Path = typer.Option(..., "--out", "-o", help="Directory; one walk-SEED/ per seed."),
    seeds: list[int] = typer.Option([1], "--seed", help="Walk seed (repeat for several)."),
    duration: float = typer.Option(240.0, "--duration", min=5.0, max=3600.0, help="Length, s."),
    area: str = typer.Option("corridor", "--area", help="corridor or office."),
    misid: float = typer.Option(
        0.0, "--misid", min=0.0, max=1.0, help="Share of observations naming a wrong lamp."
    ),
) -> None:
    """Simulate walks (client/sim/walk.py) and write each to disk, to replay with
    ``onelamp eval-walk --walk DIR`` (docs/tracking.md#walk-data-sets)."""
    from dataclasses import replace

    from client.sim.walk import WalkConfig, save_walk, simulate_walk

    if area not in ("corridor", "office"):
        raise typer.BadParameter("area must be corridor or office", param_hint="--area")
    config = replace(WalkConfig(), duration_s=duration, area=area, misid_rate=misid)
    for seed in seeds:
        walk = simulate_walk(config, seed)
        path = save_walk(walk, out / f"walk-{seed}", seed=seed, config=config)
        typer.echo(
            f"wrote {path}: {walk.t[-1] + walk.t[1]:g} s, {len(walk.frames)} lamp observations, "
            f"{walk.baro_t.size} barometer readings"
        )


def register(app: typer.Typer) -> None:
    """Add the ``simulate``, ``simulate-walk`` and ``demo-frame`` commands to ``app``."""
    app.command("simulate")(simulate_command)
    app.command("simulate-walk")(simulate_walk_command)
    app.command("demo-frame")(demo_frame_command)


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
