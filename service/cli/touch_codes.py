"""Touch codes of unlabelled objects: ``ccfg touch-code``, ``ccfg train`` (touch-code models),
``ccfg eval touch-codes`` and ``ccfg bench touch-code``; thin layers over :mod:`ccfg.models.transfer`.

Everything heavy (torch, the store, trimesh) is imported inside the commands. :func:`register` wires
them into the ``ccfg`` app and its ``train``/``eval``/``bench`` groups.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ccfg.service.cli.common import JsonOpt, OutOpt, command_line, emit_json

WeightsOpt = Annotated[Path | None, typer.Option("--weights", help="folder of the served checkpoints "
                                                                   "(default: the committed models/weights)")]



def touch_code(
    mesh: Annotated[Path, typer.Argument(help="mesh file (PLY, OBJ, STL, OFF, GLB) in any frame")],
    units: Annotated[str, typer.Option(help="length unit of MESH: m or mm")] = "m",
    as_json: JsonOpt = False,
    render: Annotated[Path | None, typer.Option("--render", help="PNG coloured by predicted code")] = None,
    category: Annotated[str | None, typer.Option(help="the object's category, if known (else groups are predicted)")]
    = None,
    ensemble: Annotated[int, typer.Option(min=1, help="training graphs to average over")] = 1,
    seed: Annotated[int, typer.Option(help="seeds surface sampling")] = 0,
    method: Annotated[str | None, typer.Option(help="gat, retrieval or fused (default: the served one)")] = None,
    weights: WeightsOpt = None,
    out: OutOpt = None,
) -> None:
    """Predict the per-point touch codes, parts and groups of an unlabelled mesh."""
    import torch

    from ccfg.models.transfer.predictor import PredictOptions, TouchCodePredictor, sample_mesh

    torch.set_num_threads(1)
    from ccfg.models.transfer.predictor import METHODS

    if units not in ("m", "mm"):
        raise typer.BadParameter("must be m or mm", param_hint="--units")
    if method is not None and method not in METHODS:
        raise typer.BadParameter(f"must be one of {', '.join(METHODS)}", param_hint="--method")
    points, normals = sample_mesh(read_checked(mesh), seed=seed)
    predictor = TouchCodePredictor.from_settings(weights_dir=weights)
    graphs = list(range(min(ensemble, predictor.n_graphs)))
    result = predictor.predict(points, normals, units=units, seed=seed,
                               options=PredictOptions(ordered=True, category=category, graphs=graphs, method=method))
    if render is not None:
        _render(mesh, units, result, render)
    if as_json or out is not None:
        emit_json(result.to_dict(), out=out, echo=as_json)
    if not as_json:
        g = result.groups
        typer.echo(f"{mesh.name}: grasp type {g['grasp_type'].group} ({100 * g['grasp_type'].probability:.0f} %), "
                   f"shape {g['shape'].group}, layout {g['layout'].group}; {len(result.parts)} part(s), "
                   f"{1000 * result.timings['total']:.0f} ms")
        for p in result.parts:
            typer.echo(f"  part {p.id}: {p.code_text}  {', '.join(p.hand_parts) or '(none)'}  ({p.points} points)")
        if result.retrieved:
            top = ", ".join(f"{o.key} ({100 * o.weight:.0f} %)" for o in result.retrieved)
            typer.echo(f"  {result.method}: aligned {top}")
        if result.explanation and result.method != "retrieval":
            top = ", ".join(f"{c.key} [{'+'.join(c.relation_kinds) or 'link'}]" for c in result.explanation[:3])
            typer.echo(f"  from: {top}")
        if result.fallback is not None:
            typer.echo(f"  fallback: {result.fallback.detail}")


def read_checked(path: Path):  # -> trimesh.Trimesh (trimesh is imported when it runs)
    """A mesh file read and checked as the service checks an upload, refused in its words (a
    :class:`~ccfg.kg.errors.CcfgError`): more faces than ``CCFG_MAX_FACES``, non-finite coordinates, no surface."""
    from ccfg.kg.errors import CcfgError
    from ccfg.kg.mesh.frame import ObjectFrameError, check_surface
    from ccfg.kg.mesh.labelled import PlyTooLarge
    from ccfg.kg.settings import get_settings
    from ccfg.models.transfer.predictor import read_mesh

    try:
        tm = read_mesh(path, max_faces=get_settings().max_faces)
        check_surface(tm.vertices, tm.faces)
    except PlyTooLarge as exc:
        raise CcfgError(f"{path.name}: {exc} (CCFG_MAX_FACES)") from exc
    except ObjectFrameError as exc:
        raise CcfgError(f"{path.name}: {exc}") from exc
    return tm


def _render(mesh_path: Path, units: str, result, out: Path) -> None:
    import numpy as np

    from ccfg.kg.mesh.labelled import UNIT_SCALE, coded_mesh
    from ccfg.kg.render.raster import pieces_from_labelled, render
    from ccfg.kg.render.sheet import contact_sheet, legend_for_codes
    from ccfg.models.transfer.predictor import read_mesh

    tm = read_mesh(mesh_path).copy()
    tm.vertices = np.asarray(tm.vertices) * UNIT_SCALE[units]
    pred, codes = coded_mesh(tm, np.asarray(result.points_m), np.asarray(result.codes))
    image = render(pieces_from_labelled(pred, codes), 384, 384, "iso")
    sheet = contact_sheet([image], [f"{mesh_path.name}: predicted touch codes"], 1, legend_for_codes(codes))
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(out, format="PNG")


def train_touch_codes(
    ctx: typer.Context,
    table1: Annotated[bool, typer.Option("--table1", help="train the other Table 1 GATs (on the served AE)")] = False,
    quick: Annotated[bool, typer.Option("--quick", help="a small version for CI")] = False,
    out_dir: Annotated[Path | None, typer.Option("--out", help="served checkpoints (default "
                                                 "$CCFG_HOME/transfer/checkpoints; models/weights ships them)")] = None,
    variants_dir: Annotated[Path | None, typer.Option("--variants", help="Table 1 GATs (default "
                                                      "$CCFG_HOME/transfer/variants)")] = None,
    seed: Annotated[int, typer.Option(help="seeds everything")] = 0,
    threads: Annotated[int, typer.Option(min=1, help="torch threads (1 is fastest on a busy 2-core CPU)")] = 1,
    gats: Annotated[list[str] | None, typer.Option("--gat", help="only this served GAT ('S+L+G' or "
                                                   "'S+L+G+embedding'), on the served auto-encoder; repeatable")]
    = None,
    as_json: JsonOpt = False,
) -> None:
    """Train models. Alone: what `ccfg up` serves (touch-code auto-encoder, group classifiers, S+L+G GAT)."""
    if ctx.invoked_subcommand is not None:
        return
    from ccfg.kg.progress import progress_bar
    from ccfg.kg.settings import get_settings
    from ccfg.kg.store import db
    from ccfg.models.transfer.train.pipeline import TrainOptions, train_all

    home = get_settings().home
    out_dir = out_dir or home / "transfer" / "checkpoints"
    variants_dir = variants_dir or home / "transfer" / "variants"
    engine = db.make_engine()
    opts = TrainOptions(out_dir=out_dir, variants_dir=variants_dir, quick=quick, table1=table1, seed=seed,
                        command=command_line(), threads=threads, only_gats=tuple(gats or ()))
    summary = train_all(engine, home, opts, progress_bar)
    summary.pop("metrics", None)
    if as_json:
        emit_json(summary)
        return
    stages = ", ".join(f"{k} {v:.0f} s" for k, v in summary["seconds"].items())
    typer.echo(f"trained ({stages}); total {summary['total_seconds'] / 60:.1f} min")
    for what, path in summary["files"].items():
        typer.echo(f"  {what}: {path}")


def eval_touch_codes(
    out: Annotated[Path, typer.Option("--out", help="report JSON (the .md is written beside it)")] = Path(
        "reports/touch_codes.json"),
    figure: Annotated[Path | None, typer.Option("--figure", help="label-vs-prediction PNG")] = Path(
        "docs/touch_codes.png"),
    weights: WeightsOpt = None,
    variants_dir: Annotated[Path | None, typer.Option("--variants", help="Table 1 GATs (default "
                                                      "$CCFG_HOME/transfer/variants)")] = None,
    per_category: Annotated[int | None, typer.Option(help="test objects per category (default all)")] = None,
    ensemble: Annotated[int, typer.Option(min=2, help="training graphs of the ensemble row")] = 5,
    live_category: Annotated[str, typer.Option(help="unseen category of the live import ('auto': the worst)")]
    = "auto",
    bench_runs: Annotated[int, typer.Option(min=1, help="timed predictions in the speed measurement")] = 20,
    seed: Annotated[int, typer.Option(help="seeds graph choice and ablations")] = 0,
    as_json: JsonOpt = False,
) -> None:
    """Table 1 (every row with its own GAT), Ablation II, YCB scans, live import and speed."""
    import json

    import torch

    from ccfg.kg.progress import progress_bar
    from ccfg.kg.settings import get_settings
    from ccfg.kg.store import db
    from ccfg.models.transfer.evaluate.report import ReportFiles, goals, run_evaluation
    from ccfg.models.transfer.evaluate.table1 import EvalOptions
    from ccfg.models.weights import weight_path

    torch.set_num_threads(1)
    home = get_settings().home
    opts = EvalOptions(weights_dir=weights or weight_path("touch_ae.pt").parent,
                       variants_dir=variants_dir or home / "transfer" / "variants", seed=seed, ensemble=ensemble,
                       per_category=per_category, live_category=live_category, bench_runs=bench_runs)
    files = ReportFiles(out, out.with_suffix(".md"), figure)
    report = run_evaluation(db.make_engine(), home, opts, progress_bar, files, command_line())
    if as_json:
        typer.echo(json.dumps(report, indent=2))
        return
    for goal, measured, met in goals(report):
        typer.echo(f"{'met   ' if met else 'MISSED' if met is not None else 'n/a   '} {goal}: {measured}")
    typer.echo(f"wrote {out} and {out.with_suffix('.md')}" + (f" and {figure}" if figure else ""))


def bench_touch_code(
    runs: Annotated[int, typer.Option(min=1, help="timed predictions")] = 30,
    weights: WeightsOpt = None,
    seed: Annotated[int, typer.Option(help="seeds object poses")] = 0,
    as_json: JsonOpt = False,
    out: OutOpt = None,
) -> None:
    """p50/p90 of one prediction for 2048 points (normalise, encode, classify, attach, GAT, retrieval, decode),
    the served method and each method side by side."""
    import torch

    from ccfg.models.transfer.evaluate.bench import bench
    from ccfg.models.transfer.evaluate.table1 import test_nodes
    from ccfg.models.transfer.predictor import TouchCodePredictor

    torch.set_num_threads(1)
    predictor = TouchCodePredictor.from_settings(weights_dir=weights)
    nodes = test_nodes(predictor.engine)
    keys = [n.key for n in nodes[:: max(1, len(nodes) // 10)]][:10]
    result = bench(predictor, keys, runs=runs, seed=seed)
    emit_json(result, out=out, echo=as_json)
    if not as_json:
        typer.echo(f"touch code ({result['method']}) p50 {1000 * result['p50_s']:.1f} ms, p90 "
                   f"{1000 * result['p90_s']:.1f} ms (2048 raw points); sample order p50 "
                   f"{1000 * result['sample_order']['p50_s']:.1f} ms; p50 by method: "
                   + ", ".join(f"{m} {1000 * v:.1f} ms" for m, v in result["by_method_p50_s"].items()))


def register(app: typer.Typer, train_app: typer.Typer, eval_app: typer.Typer, bench_app: typer.Typer) -> None:
    """``ccfg touch-code``, ``ccfg train [--table1|--quick]``, ``ccfg eval touch-codes``, ``ccfg bench touch-code``."""
    app.command("touch-code")(touch_code)
    train_app.callback(invoke_without_command=True)(train_touch_codes)
    eval_app.command("touch-codes")(eval_touch_codes)
    bench_app.command("touch-code")(bench_touch_code)


__all__ = ["bench_touch_code", "eval_touch_codes", "register", "touch_code", "train_touch_codes"]
