"""Before/after golden grasps: the same requests through the old and the new synthesize API."""
import json, sys, time
import numpy as np
from ccfg.kg.catalog.shapes import generate
from ccfg.kg.ontology import default_ontology

STEPS = (20, 40)
CASES = [  # category, shape seed, k, seed, rotation_prior, plane, success, mass
    ("hammer", 0, 1, 0, "default", False, "holding", None),
    ("hammer", 1, 8, 3, "default", False, "holding", None),
    ("mug", 0, 3, 1, "none", True, "holding", 0.3),
    ("drill", 0, 2, 5, "default", False, "holding", None),
    ("pen", 0, 4, 2, "none", False, "contact", None),
    ("scissors", 0, 1, 7, "default", False, "holding", 0.1),
    ("mouse", 0, 2, 0, "default", True, "holding", None),
    ("key", 0, 3, 4, "none", False, "holding", None),
    ("lotion_pump", 0, 1, 9, "default", False, "holding", None),
    ("electric_shaver", 0, 2, 1, "default", False, "holding", None),
]
onto = default_ontology()
try:
    from ccfg.synthesis.options import GraspOptions
    from ccfg.synthesis.synthesize import GraspTarget, SynthesisRequest, synthesize, synthesize_many
    NEW = True
except ImportError:
    from ccfg.synthesis.synthesize import GraspRequest, synthesize, synthesize_many
    NEW = False

def run_case(c, batch=False):
    cat, shape, k, seed, prior, plane, success, mass = c
    lm = generate(cat, shape).mesh
    codes = [onto.categories[cat].part(n).touch_code for n in lm.part_names]
    gt = onto.categories[cat].grasp_type
    z = float(lm.mesh.vertices[:, 2].min()) if plane else None
    if NEW:
        return (GraspTarget(obj=lm, touch_codes=codes, grasp_type=gt, frame="canonical"),
                GraspOptions(k=k, seed=seed, rotation_prior=prior, support_plane_z=z, steps=STEPS, success=success, mass_kg=mass))
    return dict(obj=lm, touch_codes=codes, grasp_type=gt, k=k, seed=seed, frame="canonical", rotation_prior=prior,
                support_plane_z=z, steps=STEPS, success=success, mass_kg=mass)

def call(args):
    if NEW:
        return synthesize(*args)
    return synthesize(**args)

def rec(gs):
    return [dict(rank=g.rank, success=g.success, cand=g.rotation_candidate.index, q=g.joint_positions,
                 palm=np.asarray(g.palm_pose.matrix).tolist(), energy=g.energy["total"], reason=g.reason)
            for g in gs]

out = {"new": NEW, "alone": [], "batch": []}
t0 = time.time()
args = [run_case(c) for c in CASES]
for a in args:
    out["alone"].append(rec(call(a)))
if NEW:
    reqs = [SynthesisRequest(t, o) for t, o in args]
else:
    reqs = [GraspRequest(**a) for a in args]
out["batch"] = [rec(g) for g in synthesize_many(reqs)]
out["seconds"] = time.time() - t0
json.dump(out, open(sys.argv[1], "w"))
print("done", NEW, out["seconds"])
