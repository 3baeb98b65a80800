"""What the maintained benchmarks share: their argument parser, and the JSON they print, headed by
the provenance of the numbers (squirm's version and commit, the command, the machine, its CPU, the
versions of the numerical stack, the date).  Run a benchmark from the repository root as
``python benchmarks/NAME.py``; it imports this module from its own folder."""

from __future__ import annotations

import argparse
import json
import time

from squirm.studies.provenance import provenance


def parser(doc: str | None) -> argparse.ArgumentParser:
    """An argument parser whose ``--help`` shows the script's docstring as written."""
    return argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)


def header() -> dict:
    """Version, commit, command, machine, CPU, package versions and date of this run."""
    import sys

    p = provenance(["python", *sys.argv])
    return {"version": p["version"], "commit": p["commit"], "command": p["command"].removeprefix("squirm "),
            "machine": p["machine"], "cpu": p["cpu"], "packages": p["packages"], "date": time.strftime("%Y-%m-%d")}


def emit(name: str, **fields) -> None:
    """Print the benchmark's result as one JSON document, after its provenance."""
    print(json.dumps({"benchmark": name, **header(), **fields}, indent=1))
