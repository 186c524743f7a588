"""``ccfg bench <what>``: speed benchmarks on this machine, JSON out (medians of several runs)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, cast

import typer

from ccfg.service.cli.common import JsonOpt, OutOpt, RotationPriorOpt, command_line, emit_json, new_app
from ccfg.service.types import JsonObject

bench_app = new_app("Speed benchmarks (JSON out).")



@bench_app.command("grasp")
def grasp(
    runs: Annotated[int, typer.Option(min=1, help="timed runs per object and batch size")] = 5,
    as_json: JsonOpt = False,
    out: OutOpt = None,
    rotation_prior: RotationPriorOpt = "default",
    success: Annotated[str, typer.Option(help="success meanings to time side by side, the first reported on "
                                              "top: holding, contact (the synthesiser before grasp types)")
                       ] = "holding,contact",
) -> None:
    """p50 time of one grasp and of a batch of 8 on ten fixed test objects."""
    from ccfg.synthesis.synthesize import SUCCESS_CHOICES, SuccessChoice, parse_rotation_prior
    from ccfg.synthesis.tools.bench import bench_grasp

    modes = tuple(m.strip() for m in success.split(",") if m.strip())
    bad = [m for m in modes if m not in SUCCESS_CHOICES]
    if bad or not modes:
        raise typer.BadParameter(f"--success takes {', '.join(SUCCESS_CHOICES)}, got {success!r}")
    result = bench_grasp(runs, parse_rotation_prior(rotation_prior), success=cast("tuple[SuccessChoice, ...]", modes))
    emit_json(result, out=out, echo=as_json)
    if not as_json:
        extra = "".join(f"; {m}: single {result[m]['single']['p50_s']:.3f} s, "
                        f"batch8 {result[m]['batch8']['p50_s']:.3f} s" for m in modes[1:])
        typer.echo(f"{modes[0]}: single p50 {result['single']['p50_s']:.3f} s, batch8 p50 "
                   f"{result['batch8']['p50_s']:.3f} s, preprocess p50 {result['preprocess']['p50_s']:.3f} s{extra}")


@bench_app.command("fk")
def fk(
    steps: Annotated[int, typer.Option(min=1, help="steps per timed repeat")] = 200,
    repeats: Annotated[int, typer.Option(min=1, help="timed repeats (the median is reported)")] = 7,
    as_json: JsonOpt = False,
    out: OutOpt = None,
) -> None:
    """Forward kinematics + backward of the hand's surface points: ours against pytorch-kinematics (ms/step)."""
    import torch

    from ccfg.synthesis.tools.bench import bench_fk

    torch.set_num_threads(1)
    result = bench_fk(n_steps=steps, repeats=repeats)
    emit_json(result, out=out, echo=as_json)
    if not as_json:
        for key, value in result.items():
            typer.echo(f"{key}: {value:.3f} ms/step")


@bench_app.command("startup")
def startup(
    key: Annotated[str, typer.Option("--object", help="stored object to grasp")] = "drill/0000",
    runs: Annotated[int, typer.Option(min=1, help="fresh processes per measurement")] = 5,
    as_json: JsonOpt = False,
    out: OutOpt = None,
) -> None:
    """Start-up cost of the CLI: `ccfg --help`, and a cold `ccfg grasp` beyond its synthesis time."""
    from ccfg.service.bench.startup import bench_startup

    result = bench_startup(key, runs)
    emit_json(result, out=out, echo=as_json)
    if not as_json:
        g = result["grasp"]
        typer.echo(f"ccfg --help p50 {result['help_s']['p50']:.2f} s; cold grasp p50 {g['wall_p50_s']:.2f} s "
                   f"of which synthesis {g['synthesis_p50_s']:.2f} s, overhead {g['overhead_p50_s']:.2f} s")


@bench_app.command("pipeline")
def pipeline(
    repeats: Annotated[int, typer.Option(min=1, help="passes over the objects")] = 3,
    catalog: Annotated[int, typer.Option(min=0, help="catalog test objects per Table 2 category (0: none)")] = 1,
    ycb: Annotated[bool, typer.Option(help="also the YCB scans")] = True,
    http: Annotated[bool, typer.Option(help="also end to end over HTTP (a service in a child process)")] = True,
    k_beside: Annotated[int, typer.Option("--k-beside", min=1, help="candidates of the K > 1 row")] = 8,
    as_json: JsonOpt = False,
    out: OutOpt = None,
) -> None:
    """p50/p90 per stage (data, touch-code transfer, grasp, end-to-end HTTP), ours beside the paper's configuration."""
    from ccfg.kg.errors import CcfgError
    from ccfg.kg.progress import progress_bar
    from ccfg.service.bench.pipeline import bench_pipeline, catalog_objects, scan_objects
    from ccfg.service.settings import get_settings

    objects = (catalog_objects(get_settings().home, per_category=catalog) if catalog else []) + (
        scan_objects() if ycb else [])
    if not objects:
        raise CcfgError("no objects to run: give --catalog N or --ycb (with the scans in place)")
    with progress_bar("bench pipeline", disable=as_json) as progress:
        result: JsonObject = {"command": command_line()}
        result |= bench_pipeline(objects, repeats, k_beside, http, progress=progress)
    emit_json(result, out=out, echo=as_json)
    if not as_json:
        typer.echo("p50 (s): " + ", ".join(f"{s} {result[f'{s}_s']['p50']:.3f}" for s in
                                           ("data", "transfer", "grasp", "end_to_end") if f"{s}_s" in result)
                   + "; ours / paper configuration: " + ", ".join(
                       f"{k} {v:.2f}" for k, v in result["paper_config_ratio"].items()))


@bench_app.command("load")
def load(
    clients: Annotated[int, typer.Option(min=1, max=64, help="concurrent clients")] = 8,
    seconds: Annotated[float, typer.Option(min=1, max=600, help="length of each run (s)")] = 60.0,
    as_json: JsonOpt = False,
    out: OutOpt = None,
) -> None:
    """Concurrent grasp requests against a service on loopback, micro-batching on and off."""
    from ccfg.service.bench.load import bench_load

    result: JsonObject = {"command": command_line()} | bench_load(clients=clients, seconds=seconds)
    emit_json(result, out=out, echo=as_json)
    if not as_json:
        for mode in ("batching_on", "batching_off"):
            r = result[mode]
            typer.echo(f"{mode}: {r['throughput_rps']:.2f} grasps/s, p50 {r['p50_s']:.2f} s, p99 {r['p99_s']:.2f} s, "
                       f"{r['errors']} errors")


@bench_app.command("scale")
def scale(
    sizes: Annotated[str, typer.Option(help="store sizes (objects), comma-separated, ascending")] = "1768,10000,30000,"
                                                                                                    "100000",
    postgres: Annotated[str | None, typer.Option(help="PostgreSQL server URL for the PostgreSQL run (a scratch "
                                                      "database is created and dropped); none: SQLite only")] = None,
    queries: Annotated[int, typer.Option(min=1, help="touch-code predictions per size")] = 10,
    adds: Annotated[int, typer.Option(min=1, help="objects added per size")] = 5,
    as_json: JsonOpt = False,
    out: OutOpt = None,
) -> None:
    """Touch-code and add-object latency as synthetic known objects grow the store (scratch copies)."""
    from ccfg.kg.errors import CcfgError
    from ccfg.kg.progress import progress_bar
    from ccfg.kg.store.db import make_engine
    from ccfg.service.bench.scale import ScaleRun, bench_scale
    from ccfg.service.settings import get_settings

    try:
        ns = [int(x) for x in sizes.split(",")]
    except ValueError as exc:
        raise CcfgError(f"--sizes must be integers separated by commas, got {sizes[:60]!r}") from exc
    if ns != sorted(ns) or ns[0] < 1:
        raise CcfgError("--sizes must be positive and ascending")
    engine = make_engine()
    try:
        with progress_bar("bench scale", disable=as_json) as progress:
            result: JsonObject = {"command": command_line()}
            result |= bench_scale(engine, get_settings().home, postgres, ScaleRun(ns, queries, adds), progress=progress)
    finally:
        engine.dispose()
    emit_json(result, out=out, echo=as_json)
    if not as_json:
        typer.echo(f"touch-code latency at {ns[-1]} objects / the ungrown store beside it: "
                   f"{result['latency_ratio_100k']:.2f}; "
                   f"adding an object p50 {1000 * result['add_object_s']:.1f} ms")


@bench_app.command("reliability")
def reliability(
    operations: Annotated[int, typer.Option(min=1, help="admin operations per database")] = 200,
    crash_trials: Annotated[int, typer.Option(min=0, help="kill -9 trials (spread over the databases)")] = 10,
    databases: Annotated[str, typer.Option(help="comma-separated: sqlite, postgresql")] = "sqlite,postgresql",
    postgres: Annotated[str, typer.Option(help="PostgreSQL server URL (a scratch database is created and dropped)")
                        ] = "postgresql+psycopg://postgres@127.0.0.1:5432/test",
    seed: Annotated[int, typer.Option(help="seeds the operations and the crash delays")] = 0,
    as_json: JsonOpt = False,
    out: OutOpt = None,
) -> None:
    """Concurrent admin writes and kill -9 mid-upload on a tiny home: 5xx, inconsistent rows, orphans, lost writes
    (the .md of --out beside it)."""
    from ccfg.kg.errors import CcfgError
    from ccfg.service.bench.reliability import ReliabilityRun, bench_reliability, report_md
    from ccfg.service.cli.common import write_text

    dbs = tuple(d.strip() for d in databases.split(",") if d.strip())
    if not dbs or set(dbs) - {"sqlite", "postgresql"}:
        raise CcfgError(f"--databases takes sqlite and/or postgresql, got {databases[:60]!r}")

    def progress(done: int, total: int, what: str) -> None:
        typer.echo(f"bench reliability: {done}/{total} {what}", err=True)

    run = ReliabilityRun(operations, crash_trials, dbs, postgres, seed)
    result: JsonObject = {"command": command_line()} | bench_reliability(run, progress=progress)
    emit_json(result, out=out, echo=as_json)
    if out is not None:
        write_text(out.with_suffix(".md"), report_md(result))
    if not as_json:
        typer.echo(f"5xx {result['server_errors']}, inconsistent rows {result['inconsistent_rows']}, lost accepted "
                   f"writes {result['lost_accepted_writes']}, orphans after {result['crash']['trials']} crashes "
                   f"{result['orphans_after_crashes']}: goals {'met' if result['goals_met'] else 'NOT met'}")


@bench_app.command("report")
def report(
    pipeline_json: Annotated[Path, typer.Option("--pipeline", help="ccfg bench pipeline JSON")] = Path(
        "reports/bench_pipeline.json"),
    load_json: Annotated[Path, typer.Option("--load", help="ccfg bench load JSON")] = Path("reports/bench_load.json"),
    scale_json: Annotated[Path, typer.Option("--scale", help="ccfg bench scale JSON")] = Path(
        "reports/bench_scale.json"),
    out: Annotated[Path, typer.Option(help="report JSON (a .md is written beside it)")] = Path(
        "reports/benchmarks.json"),
    docs: Annotated[Path, typer.Option(help="folder of latency.png and scale.png")] = Path("docs"),
) -> None:
    """reports/benchmarks.json and .md, docs/latency.png and docs/scale.png from the three benchmarks' JSON."""
    from ccfg.kg.errors import CcfgError
    from ccfg.service.bench.report import write_report

    for p in (pipeline_json, load_json, scale_json):
        if not p.is_file():
            raise CcfgError(f"{p}: no such file (run the benchmark with --out {p} first)")
    try:
        parts = [json.loads(p.read_text()) for p in (pipeline_json, load_json, scale_json)]
    except json.JSONDecodeError as exc:
        raise CcfgError(f"a benchmark JSON is not valid JSON: {exc}") from exc
    paths = write_report(parts[0], parts[1], parts[2], out=out, docs=docs)
    typer.echo("wrote " + ", ".join(str(p) for p in paths))
