"""What a measurement ran on: one description for every bench, evaluation and training summary.

Figures from machines of the same kind differ (CPU model, SIMD width, load), so every report names the
machine: CPU model from ``/proc/cpuinfo``, core count, load average at the time, Python and, when it is
imported, torch and its thread count.
"""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path
from typing import Any


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else what :mod:`platform` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def describe() -> dict[str, Any]:
    """``{"cpu", "cores", "load_average_1_5_15", "python"[, "torch", "torch_threads"]}``."""
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    out: dict[str, Any] = {"cpu": cpu_model(), "cores": os.cpu_count(),
                           "load_average_1_5_15": [round(x, 2) for x in load], "python": platform.python_version()}
    torch = sys.modules.get("torch")
    if torch is not None:
        out |= {"torch": torch.__version__, "torch_threads": torch.get_num_threads()}
    return out


def describe_text(d: dict[str, Any] | None = None) -> str:
    """:func:`describe` (or a description it made before, ``d``) in one line, e.g. ``AMD EPYC, 2 CPU cores,
    load 1.9, Python 3.11.7, torch 2.13.0``."""
    d = describe() if d is None else d
    text = f"{d['cpu']}, {d['cores']} CPU cores, load {d['load_average_1_5_15'][0]}, Python {d['python']}"
    return text + (f", torch {d['torch']} ({d['torch_threads']} threads)" if "torch" in d else "")
