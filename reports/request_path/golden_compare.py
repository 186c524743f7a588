import json, sys
import numpy as np
a, b = (json.load(open(p)) for p in sys.argv[1:3])
worst_q = worst_p = 0.0; diffs = 0; n = 0
for name in ("alone", "batch"):
    for ca, cb in zip(a[name], b[name], strict=True):
        for ga, gb in zip(ca, cb, strict=True):
            n += 1
            same = ga["rank"] == gb["rank"] and ga["success"] == gb["success"] and ga["cand"] == gb["cand"]
            diffs += not same
            worst_q = max(worst_q, float(np.abs(np.subtract(ga["q"], gb["q"])).max()))
            worst_p = max(worst_p, float(np.abs(np.subtract(ga["palm"], gb["palm"])).max()))
# batch vs alone within the new run
wb = 0.0; bd = 0
for ca, cb in zip(b["alone"], b["batch"]):
    for ga, gb in zip(ca, cb):
        bd += not (ga["rank"] == gb["rank"] and ga["success"] == gb["success"] and ga["cand"] == gb["cand"])
        wb = max(wb, float(np.abs(np.subtract(ga["q"], gb["q"])).max()))
print(json.dumps({"grasps_compared": n, "rank_success_candidate_mismatches": diffs, "max_joint_diff_rad": worst_q,
                  "max_palm_diff": worst_p, "new_batch_vs_alone_mismatches": bd, "new_batch_vs_alone_max_joint_rad": wb,
                  "successes_before": sum(g["success"] for c in a["alone"] for g in c),
                  "successes_after": sum(g["success"] for c in b["alone"] for g in c)}, indent=1))
