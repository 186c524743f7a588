"""``docs/simulation.png``: strips of frames of simulated lifts and disturbances, one row per trial.

Each named catalog object gets its best-of-8 ground-truth-code grasp (seed 0, as in
:mod:`ccfg.synthesis.tools.eval_grasps`), simulated under the fixed protocol with gravity along -z; the
row shows the frames of :func:`~ccfg.synthesis.physics.simulate.frame_times` (the pre-grasp at the start,
the grasp reached, squeezed, the lift done, the end of the lift phase, mid-disturbance and the end), with
the verdict on the last frame. The hand meshes are gymnasium-robotics' (its
``LICENSE.md`` is written beside the picture).
"""

from __future__ import annotations

import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ccfg.synthesis.physics.simulate import Simulator

DEFAULT_OBJECTS = ("drill/0000", "bottle/0026", "mug/0030")


def simulation_figure(out: Path, objects: Sequence[str] = DEFAULT_OBJECTS, simulator: Simulator = "pybullet",
                      seed: int = 0) -> Path:
    """Simulate each object's best grasp and write the strip sheet to ``out`` (PNG)."""
    from ccfg.synthesis.hand.shadow_hand import license_path
    from ccfg.synthesis.inputs import from_store
    from ccfg.synthesis.options import GraspOptions
    from ccfg.synthesis.physics.frames import frame_strip
    from ccfg.synthesis.physics.simulate import TrialSpec, frame_times, object_body
    from ccfg.synthesis.physics.simulate import simulate as run
    from ccfg.synthesis.synthesize import default_hand, synthesize

    rows = []
    for key in objects:
        gi = from_store(key)
        grasp = synthesize(gi.target(), GraspOptions(k=8, seed=seed, rotation_prior="default"))[0]
        mesh = gi.mesh_in_metres()
        body = object_body(mesh)
        res = run(grasp, mesh, simulator=simulator, trials=TrialSpec(seed=seed, snapshot_times=frame_times()),
                  body=body)
        rows.append((f"{key} ({simulator})", res.trials[0], mesh.mesh, body.mass.com, body.mass.mass))
    out = frame_strip(rows, default_hand(), Path(out))
    shutil.copyfile(license_path(), out.with_name(f"{out.stem}.LICENSE.md"))
    return out
