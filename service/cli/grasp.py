"""``ccfg grasp``: functional grasps of a stored object or a labelled mesh, as JSON, PNG and GLB."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any, Optional

import numpy as np
import typer

from ccfg.kg.errors import CcfgError
from ccfg.kg.mesh.labelled import UNIT_SCALE
from ccfg.kg.progress import progress_bar
from ccfg.synthesis.inputs import GraspInput, GraspInputError, from_mesh_file, from_store
from ccfg.synthesis.synthesize import parse_rotation_prior


def parse_support_plane(text: str | None) -> float | None:
    """``"z=0.0"`` (caller units) -> 0.0."""
    if text is None:
        return None
    key, _, value = text.partition("=")
    try:
        if key.strip() != "z":
            raise ValueError
        return float(value)
    except ValueError:
        raise GraspInputError(f"--support-plane must look like z=0.0, got {text!r}") from None


def grasp_document(gi: GraspInput, grasps: list[Any]) -> dict[str, Any]:
    """The JSON answer: the object, then the grasps best first."""
    return {
        "object": {"name": gi.name, "category": gi.category, "grasp_type": gi.grasp_type, "units_in": gi.units,
                   "part_names": gi.mesh.part_names, "touch_codes": gi.touch_codes,
                   "frame": "the input's own frame; every length in metres, quaternions (w, x, y, z)"},
        "grasps": [g.to_dict() for g in grasps],
    }


def render_outputs(gi: GraspInput, grasp: Any, png: Path | None, glb: Path | None) -> None:
    """Write the picture and/or the GLB scene of one grasp (object frame, metres)."""
    from ccfg.synthesis.scene import export_grasp_glb, render_grasp_png
    from ccfg.synthesis.synthesize import default_hand

    hand, lm = default_hand(), gi.mesh_in_metres()
    args = (hand, grasp.q(), grasp.palm_matrix(), lm, gi.touch_codes)
    title = f"{gi.name} ({gi.category}, {gi.grasp_type} grasp): " + (
        "success" if grasp.success else f"FAILED: {grasp.reason}")
    try:
        if png:
            render_grasp_png(*args, png, title=title)
        if glb:
            export_grasp_glb(*args, glb)
    except OSError as exc:
        raise CcfgError(f"cannot write {exc.filename}: {exc.strerror}") from exc


def grasp(
    mesh: Annotated[Optional[Path], typer.Argument(help="labelled PLY (face property 'part'), with --category")] = None,
    object_key: Annotated[Optional[str], typer.Option("--object", help="stored object key, e.g. drill/0031")] = None,
    category: Annotated[Optional[str], typer.Option(help="category of MESH (its parts name the labels)")] = None,
    units: Annotated[str, typer.Option(help="length unit of MESH: m or mm")] = "m",
    candidates: Annotated[int, typer.Option(min=1, max=64, help="candidates optimised in one batch")] = 8,
    seed: Annotated[int, typer.Option(help="random seed")] = 0,
    support_plane: Annotated[Optional[str], typer.Option(help="object rests on a table: z=VALUE (caller units)")] = None,
    rotation_prior: Annotated[str, typer.Option(help="'default' (committed checkpoint), 'none' or a path")] = "default",
    as_json: Annotated[bool, typer.Option("--json", help="print the grasps as JSON")] = False,
    render: Annotated[Optional[Path], typer.Option("--render", help="PNG of the best grasp")] = None,
    scene: Annotated[Optional[Path], typer.Option("--scene", help="GLB scene of the best grasp")] = None,
) -> None:
    """Synthesise functional Shadow-hand grasps from the object's touch codes."""
    if (mesh is None) == (object_key is None):
        raise GraspInputError("give either a MESH file or --object KEY")
    if units not in UNIT_SCALE:
        raise GraspInputError(f"--units must be m or mm, got {units!r}")
    gi = from_store(object_key) if object_key else from_mesh_file(mesh, category, units)
    grasps = gi.synthesize(k=candidates, seed=seed, rotation_prior=parse_rotation_prior(rotation_prior),
                            support_plane_z=parse_support_plane(support_plane))
    best = grasps[0]
    if render or scene:
        render_outputs(gi, best, render, scene)
    if as_json:
        typer.echo(json.dumps(grasp_document(gi, grasps), indent=2))
        return
    pos = np.round(best.palm_pose.position, 4).tolist()
    typer.echo(f"{gi.name}: {gi.grasp_type} grasp, {'success' if best.success else 'no success: ' + str(best.reason)}; "
               f"touch satisfaction {best.touch_satisfaction:.2f}, penetration {best.penetration_m * 1000:.1f} mm, "
               f"palm at {pos} m, {best.timings['total']:.2f} s")


# ------------------------------------------------------------------ synthesis / bench sub-apps
synthesis_app = typer.Typer(help="Grasp-synthesis tooling: rotation labels, evaluation, figures.", no_args_is_help=True)
bench_app = typer.Typer(help="Speed benchmarks (JSON out).", no_args_is_help=True)


@synthesis_app.command("label-rotations")
def label_rotations_cmd(
    out: Annotated[Path, typer.Option("--out", help="JSONL labels file (appended to; resumable)")] = Path(
        "var/rotation_labels.jsonl"),
    per_category: Annotated[int, typer.Option(min=1, help="training objects per seen category")] = 4,
    seed: Annotated[int, typer.Option(help="random seed")] = 0,
) -> None:
    """Run the optimiser from all 24 candidate rotations on training objects; write the best per object."""
    from ccfg.synthesis.tools.label_rotations import label_rotations

    with progress_bar("labels") as progress:
        added = label_rotations(out, per_category=per_category, seed=seed, progress=progress)
    typer.echo(f"{out}: {added} object(s) labelled")


@synthesis_app.command("evaluate")
def evaluate_cmd(
    per_category: Annotated[int, typer.Option(min=1, help="test objects per category")] = 2,
    candidates: Annotated[int, typer.Option(min=1, help="candidates per object")] = 8,
    out: Annotated[Optional[Path], typer.Option(help="report JSON (a .md is written beside it)")] = None,
    bench_json: Annotated[Optional[Path], typer.Option("--bench", help="a `ccfg bench grasp` JSON to include")] = None,
    rotation_prior: Annotated[str, typer.Option(help="'default', 'none' or a path")] = "default",
) -> None:
    """Contact, penetration and limits of the best grasp on catalog test objects (ground-truth codes)."""
    from ccfg.synthesis.tools.evaluate import evaluate, report_markdown

    with progress_bar("evaluate") as progress:
        report = evaluate(per_category, candidates, rotation_prior=parse_rotation_prior(rotation_prior),
                          progress=progress)
    bench = json.loads(bench_json.read_text()) if bench_json else None
    if out:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(report | ({"bench": bench} if bench else {}), indent=2))
        out.with_suffix(".md").write_text(report_markdown(report, bench))
    typer.echo(json.dumps(report["overall"], indent=2))


@synthesis_app.command("figure")
def figure_cmd(
    out: Annotated[Path, typer.Option("--out", help="PNG to write")] = Path("docs/grasps.png"),
    categories: Annotated[str, typer.Option(help="comma-separated categories (first test object of each)")] = (
        "drill,flashlight,trigger_sprayer,electric_teapot,spatula,mouse,gun,mug,knife,bottle,scissors,pen"),
    candidates: Annotated[int, typer.Option(min=1)] = 8,
) -> None:
    """Render the best grasp on the first test object of each category."""
    from ccfg.kg.catalog.build import first_objects
    from ccfg.synthesis.tools.figure import grasp_sheet

    names = [c.strip() for c in categories.split(",") if c.strip()]
    entries = []
    for key, _, _ in first_objects("test", 1, names):
        gi = from_store(key)
        entries.append((gi, gi.synthesize(k=candidates, seed=0, rotation_prior="default")[0]))
    grasp_sheet(entries, out)
    typer.echo(f"wrote {out} ({len(entries)} grasps)")


@bench_app.command("grasp")
def bench_grasp_cmd(
    runs: Annotated[int, typer.Option(min=1, help="timed runs per object and batch size")] = 5,
    as_json: Annotated[bool, typer.Option("--json", help="print JSON")] = False,
    out: Annotated[Optional[Path], typer.Option(help="also write the JSON here")] = None,
    rotation_prior: Annotated[str, typer.Option(help="'default', 'none' or a path")] = "default",
) -> None:
    """p50 time of one grasp and of a batch of 8 on ten fixed test objects (2 CPU cores here)."""
    from ccfg.synthesis.tools.bench import bench_grasp

    result = bench_grasp(runs, parse_rotation_prior(rotation_prior))
    text = json.dumps(result, indent=2)
    if out:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text)
    if as_json:
        typer.echo(text)
    else:
        typer.echo(f"single p50 {result['single']['p50_s']:.3f} s, batch8 p50 {result['batch8']['p50_s']:.3f} s, "
                   f"preprocess p50 {result['preprocess']['p50_s']:.3f} s")
