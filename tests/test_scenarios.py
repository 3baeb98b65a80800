"""Every preset under scenarios/ parses and runs for 2 steps at a reduced grid, and one number of
it matches a stored reference (pyro2-style regression); `squirm info` reads the file.

The number is the mean particle speed of step 0 (with ``eta_app`` of step 0 for the rheometer),
stored in ``tests/reference/presets.json``; ``SQUIRM_REGENERATE=1 pytest tests/test_scenarios.py``
rewrites it.  Tolerance 1e-6 relative: a rerun on one machine is bit for bit, and across machines
and MKL builds the direct solve differs in round-off (~1e-12) and the contact QP in its polishing
(~1e-9), while any change of the physics or the discretisation moves these numbers by far more
(the element-wise Nitsche parameter moved dense velocities by up to 1.4 % of the mean speed).
"""

import json
import os
import tomllib
from pathlib import Path

import numpy as np
import pytest

from squirm.cli import main
from squirm.io import read

ROOT = Path(__file__).parent.parent
PRESETS = sorted((ROOT / "scenarios").glob("*.toml"))
REFERENCE = Path(__file__).parent / "reference" / "presets.json"
STORED = json.loads(REFERENCE.read_text()) if REFERENCE.exists() else {}


def test_there_is_a_preset_for_every_paper_figure():
    names = " ".join(p.name for p in PRESETS)
    for fig in ("fig02", "fig03", "fig04", "fig05", "fig06", "fig07", "fig09", "fig10", "fig11"):
        assert fig in names


@pytest.mark.parametrize("preset", PRESETS, ids=lambda p: p.stem)
def test_preset_runs_two_steps_at_a_reduced_grid(preset, tmp_path, capsys):
    cfg = tomllib.loads(preset.read_text())
    dt = cfg.get("dt", 0.005)
    out = tmp_path / "x.h5"
    small = ["--n", "12", "--radius", "0.04"] if cfg["scene"] in ("suspension", "rheometer") else ["--radius", "0.05"]
    rc = main(["run", "--config", str(preset), "--grid", "60", "--t-end", f"{2 * dt}", "--save-fields", "0",
               "--out", str(out), "--quiet", *small])
    assert rc == 0, capsys.readouterr().err
    d = read(out)
    assert d["complete_steps"] == 2 and d["parameters"]["scene"] == cfg["scene"]
    for k, v in cfg.items():  # the file's other values are the run's
        if k not in ("grid", "t-end", "radius", "n", "save-fields", "out", "steps", "phi", "wall-speed"):
            assert d["parameters"][{"theta": "theta0"}.get(k, k.replace("-", "_"))] == v, k
    assert main(["info", str(out)]) == 0
    text = capsys.readouterr().out
    assert cfg["scene"] in text and "complete steps" in text and "2 of 2" in text
    got = {"mean_speed_step0": float(np.linalg.norm(d["velocity"]["value"][0], axis=1).mean())}
    if "eta_app" in d["observables"]:
        got["eta_app_step0"] = float(d["observables"]["eta_app"]["value"][0])
    if os.environ.get("SQUIRM_REGENERATE") == "1":
        STORED[preset.stem] = got
        REFERENCE.parent.mkdir(exist_ok=True)
        REFERENCE.write_text(json.dumps(STORED, indent=1, sort_keys=True) + "\n")
    assert preset.stem in STORED, f"no stored reference for {preset.stem}: run with SQUIRM_REGENERATE=1"
    for k, v in STORED[preset.stem].items():
        assert got[k] == pytest.approx(v, rel=1e-6), k


SWEEPS = sorted((ROOT / "scenarios" / "sweeps").glob("*.toml")) + sorted((ROOT / "research").glob("*/*.toml"))


@pytest.mark.parametrize("spec", SWEEPS, ids=lambda p: p.stem)
def test_sweep_specs_load_and_every_point_passes_the_checks(spec):
    from squirm.cli import _check_points
    from squirm.studies.sweep import load_spec

    _, points = load_spec(spec)
    assert points
    _check_points(spec, points)  # raises InputError naming the point otherwise
