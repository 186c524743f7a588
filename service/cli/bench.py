"""``ccfg bench <what>``: speed benchmarks on this machine, JSON out (medians of several runs)."""

from __future__ import annotations

from typing import Annotated

import typer

from ccfg.service.cli.common import JsonOpt, OutOpt, RotationPriorOpt, emit_json, new_app

bench_app = new_app("Speed benchmarks (JSON out).")


@bench_app.command("grasp")
def grasp(
    runs: Annotated[int, typer.Option(min=1, help="timed runs per object and batch size")] = 5,
    as_json: JsonOpt = False,
    out: OutOpt = None,
    rotation_prior: RotationPriorOpt = "default",
) -> None:
    """p50 time of one grasp and of a batch of 8 on ten fixed test objects."""
    from ccfg.synthesis.synthesize import parse_rotation_prior
    from ccfg.synthesis.tools.bench import bench_grasp

    result = bench_grasp(runs, parse_rotation_prior(rotation_prior))
    emit_json(result, out=out, echo=as_json)
    if not as_json:
        typer.echo(f"single p50 {result['single']['p50_s']:.3f} s, batch8 p50 {result['batch8']['p50_s']:.3f} s, "
                   f"preprocess p50 {result['preprocess']['p50_s']:.3f} s")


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
    from ccfg.service.startup import bench_startup

    result = bench_startup(key, runs)
    emit_json(result, out=out, echo=as_json)
    if not as_json:
        g = result["grasp"]
        typer.echo(f"ccfg --help p50 {result['help_s']['p50']:.2f} s; cold grasp p50 {g['wall_p50_s']:.2f} s "
                   f"of which synthesis {g['synthesis_p50_s']:.2f} s, overhead {g['overhead_p50_s']:.2f} s")
