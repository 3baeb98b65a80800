"""HDF5 output (H5MD layout) round-trips through the reader."""

import h5py
import numpy as np

from squirm.io import Writer, read
from squirm.runner import run_scene
from squirm.scenes import Common, single


def test_run_file_round_trips(tmp_path):
    c = Common(grid=40, radius=0.1, steps=3, dt=0.01, save_fields=2)
    scene = single(c, (0.4, 0.55), 0.3)
    path = tmp_path / "run.h5"
    res = run_scene(scene, path, quiet=True)
    d = read(path)
    assert d["h5md"]["creator"]["name"] == "squirm"
    assert d["box"]["boundary"] == ["periodic", "periodic"] and d["box"]["dimension"] == 2
    # positions of configurations 0..3, velocities computed on 0..2
    assert list(d["position"]["step"]) == [0, 1, 2, 3]
    assert list(d["velocity"]["step"]) == [0, 1, 2]
    for k, r in enumerate(res.records):
        assert np.array_equal(d["velocity"]["value"][k], r["v"])
        assert np.array_equal(d["angular_velocity"]["value"][k], r["omega"])
    x = d["position"]["value"]
    assert np.allclose(x[1], x[0] + 0.01 * d["velocity"]["value"][0], atol=1e-15)
    assert np.allclose(d["orientation"]["value"][1], 0.3 + 0.01 * d["angular_velocity"]["value"][0])
    p = d["parameters"]
    assert p["grid"] == 40 and p["eps"] == 1e-3 and p["method"] == "cutfem" and p["seed"] == 0
    assert abs(p["h"] - np.hypot(1 / 40, 1 / 40)) < 1e-15 and "code_version" in p
    assert list(d["fields"]["velocity"]["step"]) == [0, 2]
    assert d["fields"]["velocity"]["value"].shape == (2, d["mesh"]["nodes"].shape[0], 2)
    for name in ("step_time", "min_gap", "constraint_error", "solve_residual"):
        assert len(d["observables"][name]["step"]) == 3


def test_reader_ignores_a_half_written_step(tmp_path):
    """The ``step`` dataset is written last: a value without its step is not read."""
    from squirm.geometry import Box, Particles

    path = tmp_path / "partial.h5"
    P = Particles([[0.5, 0.5]], 0.0, 1.0, 0.1)
    with Writer(path, Box(), P, {"a": 1}) as w:
        w.configuration(0, 0.0, P)
    with h5py.File(path, "a") as f:
        g = f["particles/squirmers/position"]
        g["value"].resize(2, axis=0)
        g["value"][1] = 7.0
    d = read(path)
    assert len(d["position"]["value"]) == 1


def test_steps_written_counts_rows_and_complete_steps_checks_them(tmp_path):
    """`steps_written` (the campaign's progress poll) reads shapes only: on a sound file it
    equals `complete_steps`; a step whose values no longer match their CRC still counts as
    written but not as complete; a step without its CRC row is neither."""
    from squirm.io import complete_steps, open_file, steps_written

    path = tmp_path / "run.h5"
    run_scene(single(Common(grid=30, radius=0.1, steps=3, dt=0.01), (0.4, 0.55), 0.3), path, quiet=True)
    with open_file(path) as f:
        assert steps_written(f) == complete_steps(f) == 3
    with h5py.File(path, "a") as f:
        f["particles/squirmers/velocity/value"][1, 0, 0] += 1.0  # step 1 damaged
    with open_file(path) as f:
        assert steps_written(f) == 3 and complete_steps(f) == 1
    with h5py.File(path, "a") as f:
        f["integrity/crc32/step"].resize(2, axis=0)  # step 2 lost its CRC
    with open_file(path) as f:
        assert steps_written(f) == 2 and complete_steps(f) == 1
