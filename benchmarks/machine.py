"""Machine description shared by the benchmark scripts (stdlib only)."""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path


def cpu_model() -> str:
    """CPU model name from /proc/cpuinfo ('?' where unavailable)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "?"


def basic_info() -> dict:
    """Platform, CPU, core count and Python version."""
    return {"platform": platform.platform(), "cpu": cpu_model(), "cores": os.cpu_count(),
            "python": sys.version.split()[0]}
