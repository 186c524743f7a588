"""``ccfg simulate``, ``ccfg eval grasp-types`` and ``ccfg bench simulate``: the physics check of grasps.

Registered by :func:`register` (from ``ccfg.service.cli``). Module level imports only the standard
library and typer; pybullet, MuJoCo, trimesh and torch are imported by the commands.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, cast

import typer

from ccfg.service.cli.common import JsonOpt, OutOpt, command_line, emit_json, parse_shard, write_text
from ccfg.service.types import JsonObject

AXES_HELP = "gravity axes: 'down' (-z, catalog objects), 'six' (all six axes), or a list like '-z,+x'"


def _error(message: str) -> Exception:
    """A user error (one ``error:`` line, exit code 1)."""
    from ccfg.kg.errors import CcfgError

    return CcfgError(message)


def parse_axes(text: str, default: tuple[str, ...]) -> tuple[str, ...]:
    """``"down"`` / ``"six"`` / ``"auto"`` / ``"-z,+x"`` -> axis names."""
    from ccfg.synthesis.physics.protocol import AXES, DOWN, SIX_AXES

    if text == "auto":
        return default
    if text == "down":
        return DOWN
    if text == "six":
        return SIX_AXES
    axes = tuple(a.strip() for a in text.split(",") if a.strip())
    bad = [a for a in axes if a not in AXES]
    if bad or not axes:
        raise _error(f"--axes: unknown axis {bad or text!r}; {AXES_HELP}")
    return axes


def _grasp_from_file(path: Path, rank: int):
    """The grasp in a JSON file: a grasp, a ``ccfg grasp --json`` document (its ``grasps[rank]``), or a bare
    ``{"joint_positions": [22 rad, MJCF order], "palm_matrix": 4x4 m}`` (a grasp from elsewhere)."""
    from ccfg.synthesis.grasp import Grasp, GraspSchemaError
    from ccfg.synthesis.physics.protocol import ProtocolError
    from ccfg.synthesis.physics.scene import HandPose

    try:
        data = json.loads(path.read_text())
    except OSError as exc:
        raise _error(f"cannot read {path}: {exc.strerror}") from exc
    except json.JSONDecodeError as exc:
        raise _error(f"{path.name} is not JSON: {exc.msg} (line {exc.lineno})") from exc
    except UnicodeDecodeError as exc:
        raise _error(f"{path.name} is not JSON (not even text)") from exc
    if isinstance(data, dict) and "grasps" in data:
        grasps = data["grasps"]
        if not 0 <= rank < len(grasps):
            raise _error(f"--rank {rank}: {path.name} has {len(grasps)} grasp(s)")
        data = grasps[rank]
    if isinstance(data, dict) and "palm_matrix" in data and "schema_version" not in data:
        try:
            return HandPose(data["joint_positions"], data["palm_matrix"])
        except (KeyError, ValueError, TypeError, ProtocolError) as exc:
            raise _error(f"{path.name}: a bare grasp needs joint_positions (22) and palm_matrix (4x4): {exc}"
                         ) from exc
    try:
        return Grasp.from_json(data)
    except GraspSchemaError as exc:
        raise _error(f"{path.name}: {exc}") from exc


def _mesh_from_file(path: Path, units: str):
    import trimesh

    from ccfg.kg.mesh.labelled import UNIT_SCALE

    if units not in UNIT_SCALE:
        raise _error(f"--units must be m or mm, got {units!r}")
    if not path.exists():
        raise _error(f"no such file: {path}")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # noqa: BLE001 - trimesh raises many kinds
        raise _error(f"cannot read the mesh {path.name}: {exc}") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise _error(f"{path.name} has no triangles")
    return trimesh.Trimesh(mesh.vertices * UNIT_SCALE[units], mesh.faces, process=False)


def simulate_cmd(
    grasp_file: Annotated[Path | None, typer.Argument(help="grasp JSON (a grasp, `ccfg grasp --json` output, or "
                                                           "{joint_positions, palm_matrix})",
                                                         show_default=False)] = None,
    mesh: Annotated[Path | None, typer.Argument(help="the object's mesh (PLY/OBJ/STL) in the grasp's frame",
                                                   show_default=False)] = None,
    object_key: Annotated[str | None, typer.Option("--object", help="stored object key: synthesise, then simulate"
                                                      )] = None,
    rank: Annotated[int, typer.Option(min=0, help="which grasp of a batch (0 = best)")] = 0,
    units: Annotated[str, typer.Option(help="length unit of MESH: m or mm (grasps are in metres)")] = "m",
    simulator: Annotated[str, typer.Option(help="pybullet or mujoco")] = "pybullet",
    axes: Annotated[str, typer.Option(help=AXES_HELP + "; auto: down for --object, six for a MESH")] = "auto",
    seed: Annotated[int, typer.Option(help="seed of the disturbances (and of synthesis for --object)")] = 0,
    density: Annotated[float, typer.Option(help="object density, kg/m^3")] = 500.0,
    mass: Annotated[float | None, typer.Option(help="object mass, kg (overrides the density)")] = None,
    frames: Annotated[Path | None, typer.Option("--frames", help="write PNG frames of the first trial here")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the full result as JSON")] = False,
) -> None:
    """Simulate one grasp under the fixed success protocol (lift 5 s, disturb 5 s)."""
    from ccfg.synthesis.physics.protocol import DOWN, SIX_AXES, ProtocolError

    if simulator not in ("pybullet", "mujoco"):
        raise _error(f"--simulator must be pybullet or mujoco, got {simulator!r}")
    if object_key is not None:
        if grasp_file is not None or mesh is not None:
            raise _error("give either GRASP.json MESH or --object KEY, not both")
        from ccfg.synthesis.inputs import from_store
        from ccfg.synthesis.options import GraspOptions
        from ccfg.synthesis.synthesize import synthesize

        gi = from_store(object_key)
        grasps = synthesize(gi.target(), GraspOptions(k=max(8, rank + 1), seed=seed, rotation_prior="default"))
        grasp, obj, name = grasps[rank], gi.mesh_in_metres(), object_key
        default_axes = DOWN if gi.frame == "canonical" else SIX_AXES
    else:
        if grasp_file is None or mesh is None:
            raise _error("give GRASP.json and MESH, or --object KEY")
        grasp, obj, name = _grasp_from_file(grasp_file, rank), _mesh_from_file(mesh, units), mesh.name
        default_axes = SIX_AXES
    from ccfg.synthesis.physics.mass import MassError
    from ccfg.synthesis.physics.simulate import Simulator, TrialSpec, object_body, simulate

    try:
        res = simulate(grasp, obj, simulator=cast(Simulator, simulator),
                       trials=TrialSpec(gravity_axes=parse_axes(axes, default_axes), seed=seed),
                       body=object_body(obj, density=density, mass=mass), frames_dir=frames)
    except (ProtocolError, MassError) as exc:
        raise _error(str(exc)) from exc
    if as_json:
        typer.echo(json.dumps({"object": name, **res.as_dict()}, indent=2))
        return
    for t in res.trials:
        verdict = "held" if t.success else f"FAILED ({t.reason})"
        typer.echo(f"{name} [{simulator}, gravity {t.axis}]: {verdict}; moved {t.translation_m * 1000:.1f} mm, "
                   f"turned {t.rotation_deg:.1f} deg relative to the palm; {t.wall_s:.2f} s")
    typer.echo(f"{'success' if res.success else 'failure'} on {sum(t.success for t in res.trials)}/{len(res.trials)} "
               f"axes; mass {res.mass.mass:.3f} kg ({res.mass.volume_source} volume), {res.pieces} convex pieces"
               + (f"; frames in {frames}" if frames else ""))


def eval_grasp_types_cmd(
    per_type: Annotated[int, typer.Option(min=1, help="catalog test objects per grasp type")] = 10,
    ycb: Annotated[bool, typer.Option(help="also the YCB scans")] = True,
    grasp_types: Annotated[str | None, typer.Option(help="comma-separated grasp types (default all nine)")] = None,
    shard: Annotated[str, typer.Option(help="i/n: this process takes every n-th object from the i-th")] = "0/1",
    seed: Annotated[int, typer.Option(help="synthesis and disturbance seed")] = 0,
    cache_dir: Annotated[Path, typer.Option(help="folder of JSONL caches (one per shard; all are read)")] = Path(
        "var/grasp_types_cache"),
    out: Annotated[Path | None, typer.Option(help="report JSON (a .md is written beside it)")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Grasp types at real masses: criterion, penetration, simulated holding, before and after."""
    from ccfg.kg.progress import progress_bar
    from ccfg.synthesis.tools.grasp_types_eval import TypesConfig, evaluate, report_markdown

    i, n = parse_shard(shard)
    from ccfg.synthesis.pregrasp import GRASP_TYPES_ORDER

    types = [t.strip() for t in grasp_types.split(",")] if grasp_types else None
    bad = [t for t in types or [] if t not in GRASP_TYPES_ORDER]
    if bad:
        raise _error(f"unknown grasp types {bad}; known: {', '.join(GRASP_TYPES_ORDER)}")
    cfg = TypesConfig(per_type=per_type, seed=seed, ycb=ycb, shard=(i, n), grasp_types=types)
    command = command_line()
    with progress_bar("eval grasp types") as progress:
        rep = evaluate(cfg, cache_dir, progress, command=command)
    if out:
        write_text(out, json.dumps({k: v for k, v in rep.items() if k != "rows"} | {"rows": rep["rows"]}, indent=1))
        write_text(out.with_suffix(".md"), report_markdown(rep))
    o = rep["overall"]
    typer.echo(json.dumps({k: rep[k] for k in ("overall", "before", "ycb")}, indent=2) if as_json else
               f"after: criterion {o['criterion']}, real-mass success {o['success_real_mass']}, flag agrees "
               f"{o['flag_agrees']}; before: criterion {rep['before']['criterion']}, success "
               f"{rep['before']['success_real_mass']}")


def bench_simulate_cmd(
    runs: Annotated[int, typer.Option(min=1, help="timed runs per object and simulator")] = 3,
    as_json: Annotated[bool, typer.Option("--json", help="print JSON")] = False,
    out: OutOpt = None,
) -> None:
    """p50 wall time of one simulated trial (gravity -z): the full protocol in pybullet and MuJoCo, and the
    verify trial (MuJoCo, short protocol, coarse body)."""
    from ccfg.synthesis.tools.bench_simulate import bench_simulate

    result: JsonObject = bench_simulate(runs)
    emit_json(result, out=out, echo=as_json)
    if not as_json:
        typer.echo(f"one trial p50: pybullet {result['pybullet']['p50_s']:.2f} s, "
                   f"mujoco {result['mujoco']['p50_s']:.2f} s, verify trial {result['verify']['p50_s']:.3f} s")


def register(app: typer.Typer, eval_app: typer.Typer, bench_app: typer.Typer) -> None:
    """Add ``ccfg simulate``, ``ccfg eval grasp-types`` and ``ccfg bench simulate`` (``ccfg eval grasps`` is in
    :mod:`ccfg.service.cli.evaluate`)."""
    app.command("simulate")(simulate_cmd)
    eval_app.command("grasp-types")(eval_grasp_types_cmd)
    bench_app.command("simulate")(bench_simulate_cmd)
