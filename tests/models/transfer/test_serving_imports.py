"""Serving does not import training: the predictor loads no trainer module."""

import json
import subprocess
import sys

TRAINING = ("ccfg.models.transfer.train", "ccfg.models.rotation_prior.train", "ccfg.models.training")


def test_the_predictor_imports_no_training_module():
    code = ("import json, sys; import ccfg.models.transfer.predictor; "
            "print(json.dumps(sorted(m for m in sys.modules if m.startswith('ccfg.'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    loaded = json.loads(out.splitlines()[-1])
    assert "ccfg.models.transfer.predictor" in loaded
    assert [m for m in loaded if m.startswith(TRAINING)] == []
