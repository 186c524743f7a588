"""``ccfg train [<what>]``: labels for and training of the models the service serves.

``ccfg train`` alone trains what ``ccfg up`` serves (the touch-code models; ``--table1`` the other
Table 1 variants, ``--quick`` a small version for CI: :mod:`ccfg.service.cli.touch_codes`).

``ccfg train rotation-labels`` runs the optimiser from all 24 candidate rotations on training objects
(the rotation prior's labels); ``ccfg train rotation-prior`` trains the prior on them.
"""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import Annotated

import typer

from ccfg.service.cli.common import new_app

train_app = new_app("Train models and make their training labels.", no_args_is_help=False)


@train_app.command("rotation-labels")
def rotation_labels(
    out: Annotated[Path, typer.Option("--out", help="JSONL labels file (appended to; resumable)")] = Path(
        "var/rotation_labels.jsonl"),
    per_category: Annotated[int, typer.Option(min=1, help="training objects per seen category")] = 4,
    seed: Annotated[int, typer.Option(help="random seed")] = 0,
) -> None:
    """Run the optimiser from all 24 candidate rotations on training objects; write the best per object."""
    from ccfg.kg.progress import progress_bar
    from ccfg.synthesis.tools.label_rotations import label_rotations

    with progress_bar("labels") as progress:
        added = label_rotations(out, per_category=per_category, seed=seed, progress=progress)
    typer.echo(f"{out}: {added} object(s) labelled")


@train_app.command("rotation-prior")
def rotation_prior(
    labels: Annotated[Path, typer.Option("--labels", help="JSONL from `ccfg train rotation-labels`")],
    out: Annotated[Path, typer.Option("--out", help="checkpoint .pt to write (plus a .json sidecar)")],
    fingerprint: Annotated[str, typer.Option("--fingerprint", help="catalog fingerprint the labels came from")],
    epochs: Annotated[int, typer.Option(help="maximum epochs (early stopping may end sooner)")] = 20,
    seed: Annotated[int, typer.Option(help="seeds initialisation, batches and augmentation")] = 0,
    target: Annotated[str, typer.Option(help="soft (from the energies) or hard (one-hot best)")] = "soft",
    tau: Annotated[float, typer.Option(help="soft-target temperature, relative to each object's energy spread")] = 0.1,
    batch_size: Annotated[int, typer.Option(help="objects per step")] = 32,
    lr: Annotated[float, typer.Option(help="Adam learning rate")] = 1e-3,
    val_fraction: Annotated[float, typer.Option(help="share of keys (by hash) held out")] = 0.2,
    patience: Annotated[int, typer.Option(help="epochs without val improvement before stopping")] = 8,
    points: Annotated[int, typer.Option(help="points per object")] = 512,
    normals: Annotated[bool, typer.Option("--normals/--no-normals", help="feed point normals too")] = False,
    threads: Annotated[int, typer.Option(help="torch CPU threads (0: torch's default)")] = 0,
    quiet: Annotated[bool, typer.Option("--quiet", help="no progress bar")] = False,
) -> None:
    """Train the rotation prior and write the checkpoint and its .json sidecar."""
    from ccfg.kg.progress import progress_bar
    from ccfg.models.rotation_prior.model import RotationPriorConfig
    from ccfg.models.rotation_prior.train import Origin, TrainConfig, load_labels, train_rotation_prior

    argv = sys.argv[sys.argv.index("rotation-prior") + 1:] if "rotation-prior" in sys.argv else []
    command = "ccfg train rotation-prior " + " ".join(shlex.quote(a) for a in argv)
    mcfg = RotationPriorConfig(n_points=points, use_normals=normals)
    tcfg = TrainConfig(epochs=epochs, seed=seed, batch_size=batch_size, lr=lr, val_fraction=val_fraction,
                       patience=patience, target=target, tau=tau, threads=threads)
    tcfg.check()
    load_labels(labels, mcfg.grasp_types)  # report a bad file before any progress bar is drawn
    with progress_bar("rotation prior", disable=quiet) as progress:
        side = train_rotation_prior(labels, out, Origin(fingerprint, command), mcfg, tcfg, progress=progress)
    m = side["metrics"]

    def pct(v: float | None) -> str:
        return "n/a" if v is None else f"{100 * v:.1f}%"

    typer.echo(f"rotation prior: val top-1 {pct(m['val_top1'])}, top-3 {pct(m['val_top3'])} "
               f"(frequency baseline {pct(m['frequency_top1'])}/{pct(m['frequency_top3'])}; "
               f"{m['n_train']} train / {m['n_val']} val, best epoch {m['best_epoch']}) -> {out}")
