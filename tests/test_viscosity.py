"""`squirm viscosity` as a campaign: plan and estimate, resume, status, provenance, no import circle."""

import csv
import subprocess
import sys

import numpy as np
import pytest

from squirm.cli import main
from squirm.io import read, rewrite_prefix

# 6 disks of R = 0.05 on grid 40 at 5 %: a few tenths of a second per step
SMALL = ["--fractions", "0.05", "--grid", "40", "--radius", "0.05", "--dt", "0.01", "--workers", "2"]


def _rows(path):
    return list(csv.DictReader(line for line in open(path) if not line.startswith("#")))


def test_dry_run_prints_the_plan_with_a_measured_estimate_and_runs_nothing(tmp_path, capsys):
    out = tmp_path / "v"
    assert main(["viscosity", *SMALL, "--seeds", "0,1", "--t-end", "0.04", "--out", str(out), "--dry-run"]) == 0
    text = capsys.readouterr().out
    assert "plan: 4 runs (0 done, 0 to continue, 4 to start), 16 steps to go on 2 workers; estimated wall time" in text
    assert "measured on rheometer_0.050_active_s0" in text and "unknown" not in text
    assert not out.exists() or not list(out.glob("*.h5"))


def test_a_campaign_resumes_without_redoing_finished_runs(tmp_path, capsys):
    """Four runs finish; then one is cut back to 2 of its 5 steps (as a SIGTERM leaves it) and
    another deleted.  The rerun plans exactly that, leaves the finished files untouched,
    continues the cut run to the same numbers bit for bit, and redoes the deleted one."""
    out = tmp_path / "v"
    args = ["viscosity", *SMALL, "--seeds", "0,1", "--t-end", "0.05", "--out", str(out)]
    assert main(args) == 0
    a, p = read(out / "rheometer_0.050_active_s0.h5"), read(out / "rheometer_0.050_passive_s0.h5")
    assert np.array_equal(a["position"]["value"][0], p["position"]["value"][0])  # one configuration per seed
    assert a["alpha"].max() > 0 and p["alpha"].max() == 0
    b = read(out / "rheometer_0.050_active_s1.h5")
    assert not np.array_equal(a["position"]["value"][0], b["position"]["value"][0])
    for fig in ("eta_0.050.png", "eta_eff.png", "trajectories_0.050.png"):
        assert (out / fig).exists()
    t = read(out / "trajectories" / "rheometer_0.050_active_s0.h5")  # the run's trajectory file
    assert t["complete_steps"] == a["complete_steps"]
    assert np.abs(t["position"]["value"] - a["position"]["value"]).max() <= 2**-23
    cut, gone = out / "rheometer_0.050_active_s1.h5", out / "rheometer_0.050_passive_s1.h5"
    whole = read(cut)
    rewrite_prefix(cut, 2)
    assert read(cut)["complete_steps"] == 2
    gone.unlink()
    (out / "eta_app" / f"{gone.stem}.csv").unlink()  # else its finished export stands for it (next test)
    kept = {p: p.stat().st_mtime_ns for p in out.glob("*_s0.h5")}
    capsys.readouterr()
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "plan: 4 runs (2 done, 1 to continue, 1 to start), 8 steps to go on 2 workers" in text
    assert "recorded" in text  # the estimate came from the step times in the files
    assert {p: p.stat().st_mtime_ns for p in out.glob("*_s0.h5")} == kept
    again = read(cut)
    assert again["complete_steps"] == 5
    for k in ("eta_app", "step_time"):
        assert len(again["observables"][k]["value"]) == 5
    assert np.array_equal(again["observables"]["eta_app"]["value"], whole["observables"]["eta_app"]["value"])
    assert np.array_equal(again["position"]["value"], whole["position"]["value"])
    assert read(gone)["complete_steps"] == 5
    rows = _rows(out / "viscosity.csv")
    assert len(rows) == 1 and rows[0]["active_runs"] == "2" and rows[0]["passive_runs"] == "2"


def test_status_reports_runs_in_progress_and_the_exported_series_recompute_the_table(tmp_path, capsys):
    out = tmp_path / "v"
    assert main(["viscosity", *SMALL, "--t-end", "0.05", "--out", str(out)]) == 0
    rewrite_prefix(out / "rheometer_0.050_active_s0.h5", 3)  # as if still running
    capsys.readouterr()
    assert main(["viscosity", "--status", str(out)]) == 0
    text = capsys.readouterr().out
    assert "3 of 5 *" in text
    assert "not finished (running or stopped), kept out of the table: rheometer_0.050_active_s0 at t = 0.03" in text
    # the committed CSVs alone (no HDF5) give the table of the finished campaign
    res = tmp_path / "results"
    res.mkdir()
    (res / "eta_app").mkdir()
    for f in (out / "eta_app").glob("*.csv"):
        (res / "eta_app" / f.name).write_text(f.read_text())
    header = (res / "eta_app" / "rheometer_0.050_passive_s0.csv").read_text()
    for key in ("# commit: ", "# campaign_commits: ", "# command: squirm viscosity", "# machine: ", "# cpu: ",
                "# packages: numpy ", "# wall_s: ", "# grid: 40"):
        assert key in header
    assert main(["viscosity", "--status", str(res)]) == 0
    from squirm.studies.viscosity import collect, table

    (a,) = table(collect(res))
    (b,) = _rows(out / "viscosity.csv")
    assert float(b["passive_eta"]) == pytest.approx(a["passive_eta"], rel=1e-12)
    assert float(b["active_eta"]) == pytest.approx(a["active_eta"], rel=1e-12)


def test_a_campaign_continued_elsewhere_reports_its_exported_runs_beside_its_carried_ones(tmp_path, capsys):
    """On a new machine the finished runs exist only as their exported CSVs and an unfinished one
    as its carried run file: continuing the latter gives the table of the whole campaign, and
    the exports keep their own bytes (their provenance)."""
    out = tmp_path / "v"
    assert main(["viscosity", *SMALL, "--seeds", "0,1", "--t-end", "0.05", "--out", str(out)]) == 0
    (whole,) = _rows(out / "viscosity.csv")
    exported = {f.name: f.read_bytes() for f in (out / "eta_app").glob("*_s0.csv")}
    assert len(exported) == 2
    for f in out.glob("*_s0.h5"):  # finished on the old machine: only the exports came along
        f.unlink()
    rewrite_prefix(out / "rheometer_0.050_active_s1.h5", 3)  # carried mid-run
    capsys.readouterr()
    # the whole campaign's command: the exported runs are done, not started again
    assert main(["viscosity", *SMALL, "--seeds", "0,1", "--t-end", "0.05", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "plan: 4 runs (3 done, 2 of them kept as eta_app CSV, 1 to continue, 0 to start), 2 steps to go" in text
    assert "rheometer_0.050_active_s0: exported, 5 of 5 steps" in text
    assert not list(out.glob("*_s0.h5"))  # the exported runs were not run again
    (again,) = _rows(out / "viscosity.csv")
    assert again["active_runs"] == "2" and again["passive_runs"] == "2"
    for key in ("active_eta", "passive_eta", "active_err", "passive_err"):
        assert float(again[key]) == pytest.approx(float(whole[key]), rel=1e-12), key
    assert {f.name: f.read_bytes() for f in (out / "eta_app").glob("*_s0.csv")} == exported
    from squirm.studies.viscosity import collect

    kinds = {(r.id, r.exported) for r in collect(out)}
    assert kinds == {("rheometer_0.050_active_s0", True), ("rheometer_0.050_passive_s0", True),
                     ("rheometer_0.050_active_s1", False), ("rheometer_0.050_passive_s1", False)}
    # every run kept only as its export: nothing to run, the same table
    for f in out.glob("*.h5"):
        f.unlink()
    assert main(["viscosity", *SMALL, "--seeds", "0,1", "--t-end", "0.05", "--out", str(out)]) == 0
    assert "plan: 4 runs (4 done, 4 of them kept as eta_app CSV, 0 to continue, 0 to start), 0 steps" in \
        capsys.readouterr().out
    assert not list(out.glob("*.h5"))
    (last,) = _rows(out / "viscosity.csv")
    assert float(last["active_eta"]) == pytest.approx(float(whole["active_eta"]), rel=1e-12)


def test_sweep_and_viscosity_do_not_import_the_command_line():
    code = ("import sys, squirm.studies.sweep, squirm.studies.viscosity\n"
            "assert 'squirm.cli' not in sys.modules, 'imported squirm.cli'\n")
    subprocess.run([sys.executable, "-c", code], check=True)
    import squirm.studies.sweep
    import squirm.studies.viscosity

    for mod in (squirm.studies.sweep, squirm.studies.viscosity):
        assert "from .cli" not in open(mod.__file__).read()


@pytest.mark.parametrize("args, option", [(["--phi", "0"], "--phi"), (["--fractions", "0.7"], "--fractions"),
                                          (["--shear-rate", "0"], "--shear-rate"), (["--seeds", "1,1"], "--seeds"),
                                          (["--seeds", "x"], "--seeds"), (["--workers", "0"], "--workers"),
                                          (["--n", "0"], "--n"), (["--n", "150,x"], "--n"), (["--n", "4000"], "--n"),
                                          (["--n", "150", "--fractions", "0.1"], "--n")])
def test_viscosity_bad_input(tmp_path, capsys, args, option):
    assert main(["viscosity", *args, "--out", str(tmp_path / "v")]) == 2
    assert option in capsys.readouterr().err


def test_status_of_a_directory_without_runs_is_one_line(tmp_path, capsys):
    assert main(["viscosity", "--status", str(tmp_path)]) == 2
    assert "no rheometer runs" in capsys.readouterr().err


def test_sigterm_stops_a_campaign_with_its_files_resumable(tmp_path):
    """SIGTERM of `squirm viscosity` in a subprocess once a run has 2 steps: exit 143, one line
    saying how to continue, no traceback; the rerun finishes every run to its last step."""
    import os
    import signal
    import time

    out = tmp_path / "v"
    # 100 steps: long enough that SIGTERM lands before the end however fast a step is (30 were
    # done before the signal took effect once the small scene's step got faster)
    args = [sys.executable, "-m", "squirm", "viscosity", *SMALL, "--t-end", "1.0", "--out", str(out)]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.time()
    while time.time() - t0 < 180:
        done = [f for f in out.glob("*.h5") if _steps(f) >= 2]
        if done or proc.poll() is not None:
            break
        time.sleep(0.2)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert "interrupted by SIGTERM" in err and "rerun the same squirm viscosity command" in err
    assert "Traceback" not in err
    assert min(_steps(f) for f in out.glob("*.h5")) < 100  # it stopped before the end
    r = subprocess.run(args, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert all(read(f)["complete_steps"] == 100 for f in out.glob("*.h5"))


def _steps(f):
    try:
        return read(f)["complete_steps"]
    except Exception:  # being created
        return 0


def test_a_rerun_with_other_options_on_the_same_out_is_refused(tmp_path, capsys):
    out = tmp_path / "v"
    assert main(["viscosity", *SMALL, "--t-end", "0.02", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["viscosity", *SMALL, "--t-end", "0.02", "--integrator", "euler", "--out", str(out), "--dry-run"]) == 2
    assert "was run with integrator = ab2, this campaign asks for euler" in capsys.readouterr().err
    assert main(["viscosity", *SMALL, "--t-end", "0.04", "--out", str(out), "--dry-run"]) == 2
    assert "t-end" in capsys.readouterr().err
    for f in out.glob("*.h5"):  # kept only as the exported series: refused the same way
        f.unlink()
    assert main(["viscosity", *SMALL, "--t-end", "0.02", "--integrator", "euler", "--out", str(out), "--dry-run"]) == 2
    assert "rheometer_0.050_active_s0.csv was run with integrator = ab2, this campaign asks for euler" in \
        capsys.readouterr().err
    assert main(["viscosity", *SMALL, "--t-end", "0.04", "--out", str(out), "--dry-run"]) == 2
    assert "was run to 2 steps of dt = 0.01, this campaign asks for 4" in capsys.readouterr().err
    assert main(["viscosity", *SMALL, "--t-end", "0.02", "--out", str(out), "--dry-run"]) == 0
    assert "2 runs (2 done, 2 of them kept as eta_app CSV" in capsys.readouterr().out


def test_the_default_campaign_is_the_papers_150_300_450_disks(tmp_path, capsys):
    """Without --n or --fractions the campaign runs the paper's counts (§6.4), whose fractions
    are 10.6 / 21.2 / 31.8 %, not 10 / 20 / 30 % (141 / 283 / 424 disks); --n 3 places 3 disks."""
    from squirm.studies.campaign import campaign_fractions

    fr = campaign_fractions(None, None, 0.015)
    assert [round(f / (np.pi * 0.015**2)) for f in fr] == [150, 300, 450]
    assert [round(f, 3) for f in fr] == [0.106, 0.212, 0.318]
    small = SMALL[2:]  # without --fractions 0.05
    out = tmp_path / "v"
    assert main(["viscosity", *small, "--n", "3", "--t-end", "0.01", "--out", str(out)]) == 0
    f = out / "rheometer_0.024_active_s0.h5"  # 3 pi 0.05^2 = 0.0236
    assert read(f)["position"]["value"].shape[1] == 3


def test_the_papers_whole_run_mean_is_reported_beside_the_steady_window():
    """The paper's eta_eff is the mean over the whole run (§6.4), transient included; ours starts
    after the detected transient.  On a series with a decaying start they must differ, and each
    must be its own definition exactly."""
    from squirm.studies.viscosity import RheometerSeries, aggregate, status_rows

    rng = np.random.default_rng(3)
    runs = []
    for seed in (0, 1):
        x = 2.0 + 0.01 * rng.standard_normal(400)
        x[:40] += np.linspace(1.0, 0.0, 40)  # a transient of 40 steps
        runs.append(RheometerSeries(f"r{seed}", 0.3, "active", seed, 10, 0.3, 400, 400, 0.01, x, 1.0, {}))
    a = aggregate(runs)
    assert a["eta_whole"] == pytest.approx(np.mean([r.eta_app.mean() for r in runs]), rel=1e-14)
    assert a["eta_whole"] - a["eta"] == pytest.approx(0.05, abs=0.01)  # 40 steps x mean excess 0.5 / 400
    assert abs(a["eta"] - 2.0) < 5 * a["err"]
    assert [r["eta_whole"] for r in status_rows(runs)] == pytest.approx([r.eta_app.mean() for r in runs], rel=1e-14)


def test_the_difference_is_also_reported_seed_by_seed_with_its_scatter():
    """Per seed, d_s = (eta_a - eta_p) / eta_p of the two runs of that seed; the scatter is
    std(d_s, ddof=1) / sqrt(n).  Constant series make every steady mean exact, so both are known
    in closed form: d = (+0.10, +0.02), scatter |0.10 - 0.02| / 2 = 0.04."""
    from squirm.studies.viscosity import RheometerSeries, table

    def run(kind, seed, value):
        return RheometerSeries(f"{kind}{seed}", 0.3, kind, seed, 10, 0.3, 200, 200, 0.01, np.full(200, value), 1.0, {})

    runs = [run("passive", 0, 2.0), run("active", 0, 2.2), run("passive", 1, 2.5), run("active", 1, 2.55),
            run("active", 2, 9.0)]  # seed 2 has no passive run: left out of the seed-by-seed difference
    (row,) = table(runs)
    assert [float(x) for x in row["active_vs_passive_seeds"].split()] == pytest.approx([0.10, 0.02], abs=1e-12)
    assert row["active_vs_passive_seed_err"] == pytest.approx(0.04, abs=1e-12)
    (one,) = table(runs[:2])
    assert one["active_vs_passive_seeds"] == "+0.1000" and np.isnan(one["active_vs_passive_seed_err"])


def test_a_campaign_run_in_pieces_reports_every_run_of_its_directory(tmp_path):
    """`--seeds 1` and then `--seeds 0` on one --out: the second command's viscosity.csv, runs.csv
    and manifest hold both seeds (before, they held only the last command's runs)."""
    out = tmp_path / "v"
    for seed in ("1", "0"):
        assert main(["viscosity", *SMALL, "--seeds", seed, "--t-end", "0.02", "--out", str(out)]) == 0
    (row,) = _rows(out / "viscosity.csv")
    assert row["active_runs"] == "2" and row["passive_runs"] == "2"
    assert len(row["active_vs_passive_seeds"].split()) == 2
    assert {r["id"] for r in _rows(out / "runs.csv")} == {f"rheometer_0.050_{k}_s{s}" for k in ("active", "passive")
                                                          for s in (0, 1)}
    with open(out / "manifest.csv", newline="") as f:
        assert sorted(r["status"] for r in csv.DictReader(f)) == ["done"] * 4
    import json

    meta = json.loads((out / "campaign.json").read_text())  # every piece's runs, not the last command's
    assert meta["runs"] == [f"rheometer_0.050_{k}_s{s}" for s in (1, 0) for k in ("active", "passive")]
    assert len(meta["sessions"]) == 2
    assert all("scipy " in s["packages"] for s in meta["sessions"])  # the software of each piece


def test_the_progress_poll_counts_every_run_up_to_the_planned_total(tmp_path):
    """`run_campaign`'s poll (every `poll_s`) reports steps that never decrease and never exceed
    the planned total, and counts the first run's 5 steps while the second one (one worker)
    sets up and runs (its setup alone is many polls); the files end with all their steps."""
    from dataclasses import asdict

    import squirm.studies.campaign as V
    from squirm.scenes import Common

    c = Common(grid=40, radius=0.05, dt=0.01, t_end=0.05)
    pts = V.points(asdict(c), [0.05], 1.0, 1.0, [0])
    seen = []
    V.run_campaign(pts, tmp_path / "v", 1, on_progress=lambda done, total, n: seen.append((done, total)),
                   poll_s=0.05)
    assert seen and all(total == 10 for _, total in seen)
    done = [d for d, _ in seen]
    assert done == sorted(done) and 0 <= done[0] and 5 <= done[-1] <= 10
    assert all(read(tmp_path / "v" / f"{p.id}.h5")["complete_steps"] == 5 for p in pts)


def test_the_contact_solver_of_a_campaign_is_passed_to_every_run_and_kept(tmp_path, capsys):
    """``squirm viscosity --contact osqp``: every run file records ``contact = osqp`` as ``squirm
    run`` does, and a rerun on the same ``--out`` with another solver is refused (exit 2), as
    for every option a run was made with."""
    out = tmp_path / "v"
    assert main(["viscosity", *SMALL, "--t-end", "0.02", "--contact", "osqp", "--out", str(out)]) == 0
    files = sorted(out.glob("rheometer_*.h5"))
    assert len(files) == 2 and all(read(f)["parameters"]["contact"] == "osqp" for f in files)
    capsys.readouterr()
    assert main(["viscosity", *SMALL, "--t-end", "0.02", "--out", str(out), "--dry-run"]) == 2
    assert "was run with contact = osqp, this campaign asks for newton" in capsys.readouterr().err
    assert main(["viscosity", *SMALL, "--t-end", "0.02", "--contact", "bogus", "--out", str(out), "--dry-run"]) == 2
    assert "--contact" in capsys.readouterr().err
