"""``ccfg figure <what>``: the committed pictures (grasp sheet, pre-grasp sheet, simulation frames)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ccfg.service.cli.common import new_app

figure_app = new_app("Regenerate the documentation figures.")


@figure_app.command("grasps")
def grasps(
    out: Annotated[Path, typer.Option("--out", help="PNG to write")] = Path("docs/grasps.png"),
    categories: Annotated[str, typer.Option(help="comma-separated categories (first test object of each)")] = (
        "drill,flashlight,trigger_sprayer,electric_teapot,spatula,mouse,gun,mug,knife,bottle,scissors,pen"),
    candidates: Annotated[int, typer.Option(min=1)] = 8,
) -> None:
    """The best grasp on the first test object of each category (docs/grasps.png)."""
    from ccfg.synthesis.tools.figure import grasp_figure

    n = grasp_figure(out, [c.strip() for c in categories.split(",") if c.strip()], candidates)
    typer.echo(f"wrote {out} ({n} grasps)")


@figure_app.command("grasp-types")
def grasp_types(
    out: Annotated[Path, typer.Option("--out", help="PNG to write")] = Path("docs/grasp_types.png"),
    candidates: Annotated[int, typer.Option(min=1)] = 8,
) -> None:
    """Each grasp type on a catalog test object and a YCB scan, with its criterion (docs/grasp_types.png)."""
    from ccfg.synthesis.tools.figure import grasp_types_figure

    typer.echo(f"wrote {grasp_types_figure(out, candidates)}")


@figure_app.command("pregrasps")
def pregrasps(out: Annotated[Path, typer.Option("--out", help="PNG to write")] = Path("docs/pregrasps.png")) -> None:
    """The nine pre-grasp poses (docs/pregrasps.png)."""
    from ccfg.synthesis.pregrasp import render_pregrasp_sheet

    typer.echo(f"wrote {render_pregrasp_sheet(out)}")


@figure_app.command("simulation")
def simulation(
    out: Annotated[Path, typer.Option("--out", help="PNG to write")] = Path("docs/simulation.png"),
    objects: Annotated[str, typer.Option(help="comma-separated stored objects, one row each")] = (
        "drill/0000,bottle/0026,mug/0030"),
    simulator: Annotated[str, typer.Option(help="pybullet or mujoco")] = "pybullet",
) -> None:
    """Frames of simulated lifts and disturbances, one row per object (docs/simulation.png)."""
    from typing import cast

    from ccfg.synthesis.physics.simulate import Simulator
    from ccfg.synthesis.tools.sim_figure import simulation_figure

    if simulator not in ("pybullet", "mujoco"):
        raise typer.BadParameter("must be pybullet or mujoco", param_hint="--simulator")
    keys = [k.strip() for k in objects.split(",") if k.strip()]
    typer.echo(f"wrote {simulation_figure(out, keys, cast(Simulator, simulator))}")
