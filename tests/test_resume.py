"""Runs that lose nothing: SIGKILL / SIGINT / SIGTERM of a real subprocess, --resume,
damaged files, --overwrite (issue: reliability)."""

import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from squirm.cli import main
from squirm.io import read

# 10 squirmers at 20 % area fraction, AB2 (history in the state), contacts on
ARGS = ["run", "suspension", "--n", "10", "--radius", "0.08", "--grid", "40", "--dt", "0.03", "--steps", "8",
        "--integrator", "ab2", "--seed", "3", "--margin", "0.035", "--quiet"]  # margin: contacts within 8 steps


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    path = tmp_path_factory.mktemp("ref") / "ref.h5"
    assert main([*ARGS, "--out", str(path)]) == 0
    return read(path)


def _start(path):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", "squirm", *ARGS, "--out", str(path)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_steps(proc, path, k, timeout=120.0):
    """Poll the live file (a SWMR read) until it holds ``k`` complete steps."""
    t0 = time.time()
    while time.time() - t0 < timeout:
        if proc.poll() is not None:
            pytest.fail(f"run ended before step {k}: {proc.stderr.read()}")
        if path.exists():
            try:
                if read(path)["complete_steps"] >= k:
                    return
            except OSError:
                pass
        time.sleep(0.05)
    pytest.fail("timeout")


def _same_trajectory(a, b, tol=1e-12):
    for name in ("position", "orientation", "velocity", "angular_velocity"):
        x, y = a[name]["value"], b[name]["value"]
        assert x.shape == y.shape, name
        assert np.abs(x - y).max() <= tol, (name, np.abs(x - y).max())
    assert np.array_equal(a["image"]["value"], b["image"]["value"])


def test_reference_run_has_contacts_and_ab2(reference):
    assert reference["parameters"]["integrator"] == "ab2"
    assert reference["observables"]["active_contacts"]["value"].sum() > 0  # the warm start matters, if anything


def test_sigkill_at_a_random_step_then_resume_equals_the_uninterrupted_run(tmp_path, reference):
    path = tmp_path / "killed.h5"
    proc = _start(path)
    k = int(np.random.default_rng().integers(1, 6))
    _wait_for_steps(proc, path, k)
    time.sleep(float(np.random.default_rng().uniform(0, 0.3)))  # anywhere inside a step, the write included
    proc.kill()
    proc.wait()
    d = read(path)
    assert 1 <= d["complete_steps"] < 8
    assert main(["run", "--resume", str(path), "--quiet"]) == 0
    _same_trajectory(read(path), reference)


def test_sigint_and_sigterm_close_the_file_and_print_the_resume_hint(tmp_path, reference):
    for sig, code in ((signal.SIGINT, 130), (signal.SIGTERM, 143)):
        path = tmp_path / f"{sig.name}.h5"
        proc = _start(path)
        _wait_for_steps(proc, path, 2)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == code, err
        assert f"squirm run --resume {path}" in err and "Traceback" not in err
        d = read(path)
        assert not d["damaged"] and 2 <= d["complete_steps"] < 8
        assert len(d["position"]["step"]) == d["complete_steps"] + 1  # closed normally: the final configuration
        assert main(["run", "--resume", str(path), "--quiet"]) == 0
        _same_trajectory(read(path), reference)


def test_truncated_file_reads_up_to_the_last_sound_step_and_resumes(tmp_path, reference):
    src = tmp_path / "full.h5"
    assert main([*ARGS, "--steps", "5", "--out", str(src)]) == 0
    size = os.path.getsize(src)
    seen = set()
    for cut in (100, 1000, 3000):  # the tail of the file holds the newest steps' data
        path = tmp_path / f"cut{cut}.h5"
        shutil.copy(src, path)
        os.truncate(path, size - cut)
        d = read(path)
        K = d["complete_steps"]
        seen.add(K)
        assert d["damaged"] and K <= 5 and len(d["position"]["step"]) <= K + 1
        for name in ("velocity", "angular_velocity"):  # what is returned is exactly what was written
            assert np.array_equal(d[name]["value"], reference[name]["value"][:K])
        assert main(["run", "--resume", str(path), "--steps", "8", "--quiet"]) == 0
        _same_trajectory(read(path), reference)
    assert len(seen) > 1 and min(seen) < 5  # longer cuts lose more steps


def test_garbage_file_is_a_one_line_error(tmp_path, capsys):
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"not hdf5 at all")
    assert main(["run", "--resume", str(bad)]) == 2
    e = capsys.readouterr().err.strip()
    assert len(e.splitlines()) == 1 and "--resume" in e


def test_resume_refuses_changed_parameters(tmp_path, capsys):
    path = tmp_path / "r.h5"
    args = ["run", "single", "--grid", "30", "--radius", "0.1", "--steps", "1", "--quiet", "--out", str(path)]
    assert main(args) == 0
    capsys.readouterr()
    assert main(["run", "--resume", str(path), "--grid", "50"]) == 2
    e = capsys.readouterr().err.strip()
    assert len(e.splitlines()) == 1 and "--grid" in e and "stored" in e


def test_overwrite_is_needed_to_replace_a_file(tmp_path, capsys):
    path = tmp_path / "o.h5"
    base = ["run", "single", "--grid", "30", "--radius", "0.1", "--quiet", "--out", str(path)]
    assert main([*base, "--steps", "2"]) == 0
    assert main([*base, "--steps", "1"]) == 2 and "--overwrite" in capsys.readouterr().err
    assert read(path)["complete_steps"] == 2  # untouched
    assert main([*base, "--steps", "1", "--overwrite"]) == 0
    assert read(path)["complete_steps"] == 1


def test_divergence_stops_the_run_and_keeps_the_good_steps(tmp_path, capsys, monkeypatch):
    import squirm.runner as runner

    real = runner.build_method

    def poisoned(box, c):
        m = real(box, c)
        solve, calls = m.solve, {"n": 0}

        def bad_solve(P):
            s = solve(P)
            calls["n"] += 1
            if calls["n"] == 3:
                s.v[0, 1] = np.nan
            return s

        m.solve = bad_solve
        return m

    monkeypatch.setattr(runner, "build_method", poisoned)
    path = tmp_path / "nan.h5"
    rc = main(["run", "single", "--grid", "30", "--radius", "0.1", "--steps", "5", "--quiet", "--out", str(path)])
    e = capsys.readouterr().err.strip().splitlines()[-1]
    assert rc == 3 and "diverged at step 2" in e and "particle 0" in e and "Traceback" not in e
    d = read(path)
    assert d["complete_steps"] == 2 and not d["damaged"] and np.isfinite(d["velocity"]["value"]).all()


CARRY = os.path.join(os.path.dirname(__file__), "..", "scripts", "carry.sh")


@pytest.mark.skipif(shutil.which("xz") is None, reason="scripts/carry.sh needs xz")
def test_a_run_carried_to_another_directory_resumes_to_the_uninterrupted_run(tmp_path, reference):
    """scripts/carry.sh: a stopped run packed on one machine and restored on the next resumes
    bit for bit; a restore never replaces a run file already there, and a damaged pack is refused."""
    src = tmp_path / "here" / "r.h5"
    src.parent.mkdir()
    assert main([*ARGS, "--steps", "3", "--out", str(src)]) == 0
    pack, there = tmp_path / "carry", tmp_path / "there"
    subprocess.run([CARRY, "save", str(pack), str(src)], check=True, capture_output=True)
    subprocess.run([CARRY, "restore", str(pack), str(there)], check=True, capture_output=True)
    assert (there / "r.h5").read_bytes() == src.read_bytes()
    assert main(["run", "--resume", str(there / "r.h5"), "--steps", "8", "--quiet"]) == 0
    _same_trajectory(read(there / "r.h5"), reference)
    further = (there / "r.h5").read_bytes()
    subprocess.run([CARRY, "restore", str(pack), str(there)], check=True, capture_output=True)
    assert (there / "r.h5").read_bytes() == further  # kept: it is further on than the pack
    sums = pack / "SHA256SUMS"
    sums.write_text("0" * 64 + sums.read_text()[64:])
    r = subprocess.run([CARRY, "restore", str(pack), str(tmp_path / "elsewhere")], capture_output=True, text=True)
    assert r.returncode == 1 and "does not match" in r.stderr
    assert not list((tmp_path / "elsewhere").glob("*.h5"))
