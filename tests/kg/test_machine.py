"""The machine description every report carries."""

import os

from ccfg.kg.machine import cpu_model, describe, describe_text


def test_describe_names_cpu_cores_and_load():
    d = describe()
    assert d["cpu"] == cpu_model() and d["cpu"]
    assert d["cores"] == os.cpu_count() and len(d["load_average_1_5_15"]) == 3
    import torch  # noqa: F401 - once imported, torch and its threads are named too

    d = describe()
    assert d["torch"] and d["torch_threads"] >= 1
    text = describe_text()
    assert text.startswith(d["cpu"]) and f"{d['cores']} CPU cores" in text and "torch" in text
