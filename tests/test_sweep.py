"""`squirm sweep` on a real Dask LocalCluster of 2 worker processes."""

import csv
import os
import signal
import threading
import time

import pytest

from squirm.cli import main
from squirm.io import read
from squirm.studies.sweep import load_spec, run_sweep

SPEC = """
scene = "rheometer"
seeds = 2
[fixed]
grid = 30
radius = 0.08
steps = {steps}
[sweep]
n = [2, 3]
passive = [false, true]
"""


def _manifest(out):
    with open(out / "manifest.csv", newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture
def spec(tmp_path):
    p = tmp_path / "spec.toml"
    p.write_text(SPEC.format(steps=3))
    return p


def test_two_by_two_sweep_with_two_seeds_completes_and_a_rerun_does_no_work(spec, tmp_path, capsys, monkeypatch):
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--workers", "2", "--out", str(out)]) == 0
    rows = _manifest(out)
    assert len(rows) == 8 and len({r["id"] for r in rows}) == 8
    assert {(r["n"], r["passive"], r["seed"]) for r in rows} == {(n, p, s) for n in ("2", "3")
                                                               for p in ("False", "True") for s in ("0", "1")}
    for r in rows:
        assert r["status"] == "done" and r["complete_steps"] == "3"
        d = read(r["file"])
        assert d["parameters"]["n"] == int(r["n"]) and d["parameters"]["passive"] == (r["passive"] == "True")
        assert d["parameters"]["seed"] == int(r["seed"]) and float(r["eta_eff"]) > 1
    mtimes = {p: p.stat().st_mtime_ns for p in out.glob("*.h5")}

    import distributed

    def no_cluster(*a, **k):
        raise AssertionError("a rerun of a complete sweep started a cluster")

    monkeypatch.setattr(distributed, "LocalCluster", no_cluster)
    assert main(["sweep", str(spec), "--workers", "2", "--out", str(out)]) == 0
    assert {p: p.stat().st_mtime_ns for p in out.glob("*.h5")} == mtimes


def test_a_killed_worker_is_replaced_and_every_point_is_there_once(tmp_path):
    p = tmp_path / "spec.toml"
    p.write_text(SPEC.format(steps=8))
    _, points = load_spec(p)
    out = tmp_path / "out"
    killed = {}

    def killer(client):
        def run():
            t0 = time.time()
            while time.time() - t0 < 120:  # wait until a point is half done, then kill its worker
                for f in out.glob("*.h5"):
                    try:
                        if read(f)["complete_steps"] >= 2:
                            pids = client.run(os.getpid)
                            pid = next(iter(pids.values()))
                            os.kill(pid, signal.SIGKILL)
                            killed["pid"] = pid
                            return
                    except OSError:
                        pass
                time.sleep(0.05)

        threading.Thread(target=run, daemon=True).start()

    m = run_sweep(points, out, workers=2, on_start=killer)
    assert "pid" in killed
    rows = _manifest(out)
    assert len(rows) == 8 and len({r["id"] for r in rows}) == 8
    assert all(r["status"] == "done" and r["complete_steps"] == "8" for r in rows), rows
    assert killed["pid"] not in {int(r["worker_pid"]) for r in rows}  # its points were run by the replacement
    assert m.rows.keys() == {pt.id for pt in points}


def test_a_failing_point_is_recorded_while_the_others_complete(tmp_path, capsys):
    """A point that fails on its worker (here one the command line would have refused up
    front: `squirm sweep` checks every point first, so the library call is used)."""
    from squirm.studies.sweep import load_spec, run_sweep

    p = tmp_path / "spec.toml"
    p.write_text('scene = "suspension"\nseeds = 1\npoints = [{n = 2}, {n = 3000}]\n'
                 '[fixed]\ngrid = 30\nradius = 0.08\nsteps = 2\n')
    out = tmp_path / "out"
    _, points = load_spec(p)
    m = run_sweep(points, out, None, 2, False, lambda c: None)
    rows = {r["n"]: r for r in _manifest(out)}
    assert rows["2"]["status"] == "done"
    assert rows["3000"]["status"] == "failed" and "--n" in rows["3000"]["error"]
    assert m.path.exists()
    assert main(["sweep", str(p), "--out", str(out)]) == 2  # the command line refuses the spec before any work
    assert "point suspension_n3000_s0: --n" in capsys.readouterr().err


def test_bad_specs_are_one_line_errors(tmp_path, capsys):
    for text, what in (('scene = "nope"', "scene"), ('scene = "pair"\nseedz = 2', "seedz"),
                       ('scene = "pair"\n[fixed]\nout = "x"', "out"),
                       ('scene = "pair"\n[sweep]\ndistance = 3', "distance")):
        p = tmp_path / "s.toml"
        p.write_text(text)
        assert main(["sweep", str(p)]) == 2
        e = capsys.readouterr().err.strip()
        assert len(e.splitlines()) == 1 and what in e


def test_a_manifest_keeps_the_rows_of_earlier_sweeps_on_the_same_directory(tmp_path):
    """`squirm viscosity --n 450 --seeds 0,1` then `--seeds 0` on one --out: the second command's
    points are a different set, and the rows of the first command's other runs must survive
    (they are the only record of those runs' worker and elapsed time)."""
    from squirm.studies.sweep import Manifest, Point

    first = Manifest(tmp_path, [Point(i, "rheometer", {"n": 3}, 0) for i in ("a", "b")])
    for i in ("a", "b"):
        first.update({"id": i, "status": "done", "elapsed_s": f"1{i}"})
    second = Manifest(tmp_path, [Point(i, "rheometer", {"n": 3}, 0) for i in ("b", "c")])
    second.update({"id": "c", "status": "done", "elapsed_s": "2c"})
    rows = {r["id"]: r for r in _manifest(tmp_path)}
    assert list(rows) == ["b", "c", "a"]  # this sweep's points first, then the others
    assert (rows["a"]["status"], rows["a"]["elapsed_s"]) == ("done", "1a")  # kept as it was
    assert (rows["b"]["status"], rows["b"]["elapsed_s"]) == ("done", "1b")  # read back, as before
    assert rows["c"]["elapsed_s"] == "2c"


def test_the_workers_run_without_dasks_profiler_and_with_slow_housekeeping(tmp_path, monkeypatch):
    """sweep.QUIET_DASK reaches the nannies, their workers and the scheduler: no statistical
    profiler on the point's thread, ticks and psutil reads at most once a second.  With
    SQUIRM_DASK_DEFAULTS=1 Dask's own (10 ms, 20 ms, 100 ms) come back, so the check can fail."""
    from squirm.studies import sweep

    p = tmp_path / "spec.toml"
    p.write_text('scene = "rheometer"\nseeds = 1\n[fixed]\ngrid = 20\nradius = 0.08\nsteps = 1\nn = 2\n')
    _, points = load_spec(p)
    seen = {}

    def probe(key):
        def on_start(client):
            def times(dask_worker):
                return {k: float(v.callback_time) for k, v in dask_worker.periodic_callbacks.items()}
            seen[key] = {"worker": next(iter(client.run(times).values())),
                         "nanny": next(iter(client.run(times, nanny=True).values())),
                         "scheduler": client.run_on_scheduler(lambda dask_scheduler: times(dask_scheduler))}
        return on_start

    monkeypatch.setenv("SQUIRM_DASK_DEFAULTS", "1")
    sweep.run_sweep(points, tmp_path / "defaults", workers=1, on_start=probe("defaults"))
    monkeypatch.delenv("SQUIRM_DASK_DEFAULTS")
    sweep.run_sweep(points, tmp_path / "quiet", workers=1, on_start=probe("quiet"))
    d, q = seen["defaults"], seen["quiet"]
    assert d["worker"]["profile"] == 10 and d["worker"]["tick"] == 20 and d["nanny"]["memory_monitor"] == 100
    assert "profile" not in q["worker"] and "profile-cycle" not in q["worker"]
    for server in ("worker", "nanny", "scheduler"):
        assert q[server]["tick"] >= 1000 and q[server]["monitor"] >= 1000, (server, q[server])
    assert q["nanny"]["memory_monitor"] >= 1000
    assert "stealing" in d["scheduler"] and "stealing" not in q["scheduler"]
    assert _manifest(tmp_path / "quiet")[0]["status"] == "done"
