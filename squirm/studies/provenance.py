"""Provenance: the commit, command, machine, processor and versions of the numerical stack that a
campaign's files carry, so that every table and step time can be traced to what made it."""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from pathlib import Path


def provenance(argv: list[str] | None = None) -> dict:
    """Commit, command, machine: what a campaign's files carry so that a table can be traced."""
    from .._version import __version__

    try:
        commit = subprocess.run(["git", "-C", str(Path(__file__).parent), "rev-parse", "HEAD"], capture_output=True,
                                text=True, timeout=10).stdout.strip() or "unknown"
        here = str(Path(__file__).parent)
        dirty = subprocess.run(["git", "-C", here, "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        commit += "+dirty" if dirty else ""
    except (OSError, subprocess.SubprocessError):
        commit = "unknown"
    return {"commit": commit, "version": __version__,
            "command": " ".join(["squirm", *(sys.argv[1:] if argv is None else argv)]),
            "machine": f"{platform.node()} ({platform.machine()}, {os.cpu_count()} cores, {platform.system()})",
            "cpu": cpu_model(), "packages": package_versions()}


# the numerical stack whose versions decide a step's time (and, at round-off, its arithmetic)
STACK = ("numpy", "scipy", "scikit-fem", "mkl", "pypardiso", "numba", "pymetis", "osqp", "qdldl", "h5py", "dask")


def package_versions(names: tuple[str, ...] = STACK) -> str:
    """``name version`` of each installed package of ``names``, comma-separated (``importlib.metadata``;
    absent ones left out), so that step times of two sessions can be told apart by the software
    as well as by ``cpu_model``."""
    from importlib import metadata

    out = []
    for n in names:
        try:
            out.append(f"{n} {metadata.version(n)}")
        except metadata.PackageNotFoundError:
            pass
    return ", ".join(out)


def cpu_model() -> str:
    """The processor's model name (``/proc/cpuinfo``; ``platform.processor()`` elsewhere), so
    that recorded step times can be told apart by the machine that took them."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"
