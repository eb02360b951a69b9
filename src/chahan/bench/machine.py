"""A description of the machine a bench ran on, for the output's header and its files."""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
import sys

__all__ = ["describe", "summary_line"]


def cpu_model() -> str:
    """The CPU's marketing name: /proc/cpuinfo on Linux, sysctl on macOS, else platform's."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.lower().startswith(("model name", "hardware", "processor\t: arm")):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    if sys.platform == "darwin":
        try:
            return subprocess.run(["sysctl", "-n", "machdep.cpu.brand_string"], capture_output=True,
                                  text=True, timeout=5).stdout.strip() or platform.machine()
        except (OSError, subprocess.SubprocessError):
            pass
    return platform.processor() or platform.machine() or "unknown"


def describe(threads: int, gl_renderer: str | None = None) -> dict:
    """CPU, threads, OS, Python, numpy and numba versions, load and date (JSON-ready)."""
    import numba
    import numpy

    try:
        usable = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        usable = os.cpu_count()
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except (AttributeError, OSError):
        load = None
    out = {
        "cpu": cpu_model(),
        "logical_cpus": os.cpu_count(),
        "usable_cpus": usable,
        "threads": threads,
        "numba_max_threads": int(numba.config.NUMBA_NUM_THREADS),
        "os": platform.platform(),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "numba": numba.__version__,
        "load_average": load,
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
    }
    if gl_renderer is not None:
        out["gl_renderer"] = gl_renderer
    return out


def summary_line(m: dict) -> str:
    gl = f", GL {m['gl_renderer']}" if m.get("gl_renderer") else ""
    load = f", load {m['load_average'][0]:.2f}" if m.get("load_average") else ""
    return (f"{m['cpu']}, {m['usable_cpus']} CPUs, {m['threads']} numba thread(s); Python {m['python']}, "
            f"numpy {m['numpy']}, numba {m['numba']}; {m['os']}{gl}{load}; {m['date']}")
