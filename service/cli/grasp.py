"""``ccfg grasp``: functional grasps of a stored object or a labelled mesh, as JSON, PNG and GLB."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from ccfg.service.cli.common import JsonOpt, RotationPriorOpt, emit_json, parse_support_plane
from ccfg.service.types import JsonObject

if TYPE_CHECKING:
    from ccfg.synthesis.grasp import Grasp
    from ccfg.synthesis.inputs import GraspInput


#: The flag of each grasp option whose name differs from the option's.
FLAGS = {"k": "candidates", "support_plane_z": "support-plane", "verify_budget_s": "verify-budget"}


def grasp_document(gi: GraspInput, grasps: list[Grasp], prediction: JsonObject | None = None) -> JsonObject:
    """The JSON answer: the object (with the touch-code prediction, when predicted), then the grasps best first."""
    obj: JsonObject = {
        "name": gi.name, "category": gi.category, "grasp_type": gi.grasp_type, "units_in": gi.units,
        "part_names": gi.mesh.part_names, "touch_codes": gi.touch_codes,
        "frame": "the input's own frame; every length in metres, quaternions (w, x, y, z)"}
    if prediction is not None:
        obj["prediction"] = prediction
    return {"object": obj, "grasps": [g.to_dict() for g in grasps]}


def check_as_service(gi: GraspInput) -> None:
    """The checks the service applies to a labelled mesh with a category, in its order and words: a size a
    hand grasps in the declared units (:func:`ccfg.kg.mesh.frame.check_extent`), then
    :func:`ccfg.kg.catalog.io.check_labelled` (a size plausible for the category, every required part)."""
    from ccfg.kg.catalog.io import check_labelled
    from ccfg.kg.mesh.frame import check_extent
    from ccfg.kg.mesh.labelled import UNIT_SCALE
    from ccfg.kg.ontology import default_ontology

    check_extent(gi.mesh.mesh.vertices * UNIT_SCALE[gi.units], gi.units)
    category = default_ontology().categories[str(gi.category)]
    labels = {"face_labels": [gi.mesh.part_names[i] for i in gi.mesh.face_part]}
    check_labelled(gi.name, gi.mesh.mesh.vertices, gi.mesh.mesh.faces, labels, category, gi.units)


def warn_stale_checkpoints() -> None:
    """Print a ``warning:`` line for each committed checkpoint trained on another catalog than the store's."""
    from sqlalchemy.exc import SQLAlchemyError

    from ccfg.kg.catalog.build import FINGERPRINT_META
    from ccfg.kg.store import db, get_meta
    from ccfg.models.weights import fingerprint_warnings

    engine = db.make_engine()
    try:
        with db.session_scope(engine) as s:
            fp = get_meta(s, FINGERPRINT_META) or {}
    except (db.DatabaseError, SQLAlchemyError):
        return
    finally:
        engine.dispose()
    for line in fingerprint_warnings(fp.get("sha256")):
        typer.echo(f"warning: {line}", err=True)


def grasp(
    mesh: Annotated[Path | None, typer.Argument(
        help="labelled PLY (face property 'part') with --category, or any mesh (PLY, OBJ, STL, OFF, GLB) "
             "without: its touch codes are predicted")] = None,
    object_key: Annotated[str | None, typer.Option("--object", help="stored object key, e.g. drill/0031")] = None,
    category: Annotated[str | None, typer.Option(help="category of a labelled MESH (its parts name the labels)")] \
        = None,
    units: Annotated[str, typer.Option(help="length unit of MESH: m or mm")] = "m",
    candidates: Annotated[int, typer.Option(
        min=1, max=64, help="candidates optimised in one batch (8 here; the library and the API default to 1)")] = 8,
    seed: Annotated[int, typer.Option(help="random seed")] = 0,
    support_plane: Annotated[str | None, typer.Option(help="object rests on a table: z=VALUE (caller units)")] = None,
    rotation_prior: RotationPriorOpt = "default",
    penetration: Annotated[str, typer.Option(help="judge the success flag by the optimiser's estimate, or by the "
                                                  "mesh measure as well (slower: 0.06-0.65 s per grasp checked)")
                           ] = "estimate",
    mass_kg: Annotated[float | None, typer.Option(min=0.0001, max=50.0, help="the object's mass (kg) for the "
                                                  "holding measure (default: its category's by size, else its "
                                                  "grasp type's typical mass)")] = None,
    verify: Annotated[bool, typer.Option(
        "--verify/--no-verify", help="check the candidates in simulation before answering (MuJoCo's verify "
                                     "trial on all six gravity axes, in rank order, until one holds or the "
                                     "budget is spent): held ones first, each with its verdict")] = False,
    verify_budget: Annotated[float | None, typer.Option(
        help="the check's wall-time budget in seconds (default: $CCFG_VERIFY_BUDGET_S, else 2)")] = None,
    as_json: JsonOpt = False,
    render: Annotated[Path | None, typer.Option("--render", help="PNG of the best grasp")] = None,
    scene: Annotated[Path | None, typer.Option("--scene", help="GLB scene of the best grasp")] = None,
) -> None:
    """Synthesise functional Shadow-hand grasps from the object's touch codes (labelled or predicted)."""
    import numpy as np

    from ccfg.kg.mesh.labelled import UNIT_SCALE
    from ccfg.synthesis.inputs import GraspInputError, from_mesh_file, from_store, from_unlabelled_mesh
    from ccfg.synthesis.options import GraspOptions, OptionsError, parse_rotation_prior, verify_budget_s
    from ccfg.synthesis.scene import write_grasp_outputs
    from ccfg.synthesis.synthesize import synthesize

    if (mesh is None) == (object_key is None):
        raise GraspInputError("give either a MESH file or --object KEY")
    if units not in UNIT_SCALE:
        raise GraspInputError(f"--units must be m or mm, got {units!r}")
    try:
        options = GraspOptions(k=candidates, seed=seed, rotation_prior=parse_rotation_prior(rotation_prior),
                               support_plane_z=parse_support_plane(support_plane), mass_kg=mass_kg,
                               penetration=penetration,  # type: ignore[arg-type]  # checked by GraspOptions
                               verify=verify, verify_budget_s=verify_budget)
    except OptionsError as exc:  # named as the flag the user typed
        field, _, rest = str(exc).partition(" ")
        raise GraspInputError(f"--{FLAGS.get(field, field.replace('_', '-'))} {rest}") from None
    if verify:
        verify_budget_s(options)  # a bad $CCFG_VERIFY_BUDGET_S is refused before any work (one line)
    prediction = None
    if object_key:
        gi = from_store(object_key)
    elif category is None:
        gi, result = from_unlabelled_mesh(mesh, units, seed=seed)  # type: ignore[arg-type]
        prediction = result.to_dict()
    else:
        gi = from_mesh_file(mesh, category, units)  # type: ignore[arg-type]
        check_as_service(gi)
    if options.rotation_prior in ("default", "prior") and object_key:
        warn_stale_checkpoints()
    grasps = synthesize(gi.target(), options)
    best = grasps[0]
    if render or scene:
        write_grasp_outputs(gi, best, render, scene)
    if as_json:
        emit_json(grasp_document(gi, grasps, prediction))
        return
    pos = np.round(best.palm_pose.position, 4).tolist()
    verdict = "success" if best.success else f"no success: {best.reason}"
    if best.fallback is not None:
        verdict += f" (fallback: {best.fallback.detail})"
    typer.echo(f"{gi.name}: {gi.grasp_type} grasp{' (predicted)' if prediction else ''}, {verdict}; "
               f"touch satisfaction {best.touch_satisfaction:.2f}, penetration {best.penetration_m * 1000:.1f} mm, "
               f"palm at {pos} m, {best.timings['total']:.2f} s")
    if verify:
        typer.echo(verified_line(grasps))


def verified_line(grasps: list[Grasp]) -> str:
    """One line on the physics check of an answer's best grasp (``ccfg grasp --verify``)."""
    best, tried = grasps[0], sum(g.verified is not None for g in grasps)
    seconds = best.timings.get("verify", 0.0)
    v = best.verified
    if v is not None and v.held:
        return (f"verified: held on all {len(v.axes_held)} gravity axes in {v.simulator} "
                f"(drift {v.drift_m * 1000:.1f} mm, turn {v.rotation_deg:.1f} deg; {tried} candidate(s) simulated, "
                f"{seconds:.2f} s{', cached' if v.cached else ''})")
    if tried == 0 and best.reason and "verify needs a mesh" in best.reason:
        return "not verified: verify needs a mesh (a point set has none)"
    return f"not verified: no candidate held on all six gravity axes ({tried} simulated, {seconds:.2f} s)"
