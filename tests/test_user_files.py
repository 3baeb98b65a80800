"""Property-based: any file a user hands squirm (CSV, TOML, HDF5, sweep spec) is either
accepted (exit 0) or refused with one line naming the file, exit code 2, no traceback and
no output file left behind (docs/output.md).  Commands: ``run --init``, ``run --config``,
``run --resume``, ``info``, ``plot``, ``animate``, ``sweep``."""

import contextlib
import io
import re

import h5py
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from squirm.cli import main
from squirm.placement import PlacementError, read_init

FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def _run(args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in args])
    return rc, err.getvalue()


def _refused_or_ok(rc, err, *must_not_exist, record=True):
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith("squirm: warning")]
    assert "Traceback" not in err, err
    assert rc in (0, 2), err
    if record:
        event("accepted" if rc == 0 else "refused")
    if rc == 2:
        assert len(lines) == 1 and lines[0].startswith("squirm: error: "), err
        for p in must_not_exist:
            assert not p.exists(), p
    return lines


# -- CSV ---------------------------------------------------------------------------------
cells = st.one_of(st.sampled_from(["0.2", "0.5", "0.8", "0", "1.0", "nan", "inf", "-inf", "x", "theta", "", " 0.3 ",
                                   "1e400", "0x1", "abc"]),
                  st.floats(-0.2, 1.2).map(repr), st.text(max_size=4))
line = st.one_of(st.lists(cells, min_size=0, max_size=5).map(",".join),
                 st.lists(cells, min_size=2, max_size=4).map(";".join),
                 st.lists(cells, min_size=2, max_size=4).map("\t".join),
                 st.sampled_from(["", "# comment", "x,y,theta", "   "]), st.text(max_size=12))


@FUZZ
@given(st.lists(line, max_size=6), st.booleans())
def test_any_init_csv(tmp_path_factory, lines, binary):
    d = tmp_path_factory.mktemp("csv")
    f = d / "init.csv"
    if binary:
        f.write_bytes(("\n".join(lines)).encode("utf-8") + b"\xff\xfe\x00")
    else:
        f.write_text("\n".join(lines) + "\n")
    out = d / "x.h5"
    rc, err = _run(["run", "suspension", "--init", f, "--grid", 30, "--radius", 0.05, "--check", "--out", out])
    lines_ = _refused_or_ok(rc, err, out)
    assert not out.exists()  # --check never writes
    if rc == 2:
        assert str(f) in lines_[0]


def test_csv_rules(tmp_path):
    f = tmp_path / "i.csv"
    f.write_text("x,y,theta\n\n# a comment\n0.2,0.3,1.0  # trailing comment\n0.7,0.7,0\n")
    x, th = read_init(f)
    assert x.tolist() == [[0.2, 0.3], [0.7, 0.7]] and th.tolist() == [1.0, 0.0]
    for text, message in [("0.2,0.3\n", ":1: 2 columns, expected 3"), ("0.2,0.3,1,4\n", ":1: 4 columns"),
                          ("0.2;0.3;1\n", "separated by ';'"), ("0.2\t0.3\t1\n", "separated by '\\t'"),
                          ("0.2,nan,1\n", ":1: y = 'nan' is not finite"),
                          ("0.2,0.3,inf\n", "theta = 'inf' is not finite"),
                          ("0.2,0.3,1\n0.4,abc,1\n", ":2: y = 'abc' is not a number"),
                          ("x,y,theta\nx,y,theta\n", ":2: x = 'x' is not a number"),  # one header only
                          ("", "holds no particle"), ("x,y,theta\n# nothing\n", "holds no particle")]:
        f.write_text(text)
        with pytest.raises(PlacementError, match=re.escape(message)):
            read_init(f)
    f.write_bytes(b"\x89PNG\r\n\x1a\n\xff")
    with pytest.raises(PlacementError, match="not a text file"):
        read_init(f)


# -- HDF5 ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def real_run(tmp_path_factory):
    p = tmp_path_factory.mktemp("run") / "pair.h5"
    assert _run(["run", "pair", "--grid", 30, "--radius", 0.1, "--steps", 3, "--quiet", "--out", p])[0] == 0
    return p  # a path, not the bytes: hypothesis prints the arguments of a failing example


def _foreign_hdf5(path, groups, data):
    with h5py.File(path, "w") as f:
        for g in groups:
            f.require_group(g)
        for i, (g, v) in enumerate(zip(groups, data)):
            f[f"{g}/d{i}"] = v


foreign = st.tuples(st.lists(st.sampled_from(["particles", "particles/squirmers", "parameters", "h5md",
                                              "particles/squirmers/position", "integrity/crc32", "observables"]),
                             max_size=5, unique=True),
                    # int64: h5py stores no larger
                    st.lists(st.one_of(st.integers(-2**63, 2**63 - 1), st.floats(allow_nan=True),
                                       # HDF5 strings cannot hold NUL: h5py refuses to write them
                                       st.text(st.characters(blacklist_characters="\x00"), max_size=5)), max_size=5))


@st.composite
def user_hdf5(draw):
    """(kind, payload): random bytes, a foreign HDF5 layout, or a real run cut or with bytes flipped."""
    kind = draw(st.sampled_from(["bytes", "foreign", "cut", "flipped"]))
    if kind == "bytes":
        return kind, draw(st.one_of(st.binary(max_size=600), st.just(b"\x89HDF\r\n\x1a\n" + bytes(100))))
    if kind == "foreign":
        return kind, draw(foreign)
    return kind, (draw(st.floats(0.0, 1.0)), draw(st.lists(st.integers(0, 10**7), max_size=8)))


COMMANDS = {
    "info": lambda f, d: ["info", f],
    "plot": lambda f, d: ["plot", f, "--out", d / "figs"],
    "animate": lambda f, d: ["animate", f, "--out", d / "m.gif"],
    "resume": lambda f, d: ["run", "--resume", f, "--quiet"],
}


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(user_hdf5(), st.sampled_from(sorted(COMMANDS)))
def test_any_hdf5_file(tmp_path_factory, real_run, file, command):
    d = tmp_path_factory.mktemp("h5")
    f = d / "run.h5"
    kind, payload = file
    real = real_run.read_bytes()
    if kind == "bytes":
        f.write_bytes(payload)
    elif kind == "foreign":
        _foreign_hdf5(f, *payload)
    elif kind == "cut":
        f.write_bytes(real[: int(payload[0] * len(real))])
    else:
        b = bytearray(real)
        for k in payload[1]:
            b[k % len(b)] ^= 0xFF
        f.write_bytes(bytes(b))
    rc, err = _run(COMMANDS[command](f, d))
    lines = _refused_or_ok(rc, err, d / "m.gif")
    if rc == 2:
        assert str(f) in lines[0]
        if kind == "bytes" and not payload.startswith(b"\x89HDF"):
            assert "not an HDF5 file" in lines[0]
        if kind == "foreign":
            assert "not a squirm run" in lines[0] or "damaged" in lines[0], lines[0]


def test_the_three_kinds_of_bad_run_file_are_told_apart(tmp_path):
    junk = tmp_path / "a.h5"
    junk.write_bytes(b"hello")
    other = tmp_path / "b.h5"
    _foreign_hdf5(other, ["data"], [1.0])
    broken = tmp_path / "c.h5"
    _foreign_hdf5(broken, ["particles/squirmers", "parameters"], [1, 2])
    for f, text in [(junk, "not an HDF5 file"), (other, "an HDF5 file but not a squirm run (no /particles/squirmers)"),
                    (broken, "a squirm run damaged beyond step 0")]:
        for cmd in COMMANDS.values():
            rc, err = _run(cmd(f, tmp_path))
            assert rc == 2 and text in err and "Traceback" not in err, err


def test_a_run_file_with_a_damaged_superblock_is_refused_at_once(tmp_path, real_run):
    """A flipped status-flags byte (found by the fuzz test: flags 0xFF) made the SWMR read that
    set flags call for retry without end; the superblock's checksum refuses it first.  Run in
    a subprocess with a timeout, so that a regression fails instead of hanging the suite."""
    import subprocess
    import sys

    b = bytearray(real_run.read_bytes())
    b[11] ^= 0xFF
    f = tmp_path / "flags.h5"
    f.write_bytes(bytes(b))
    r = subprocess.run([sys.executable, "-m", "squirm", "info", str(f)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "superblock is damaged" in r.stderr and "Traceback" not in r.stderr, r.stderr


# -- TOML: --config and sweep specs ---------------------------------------------------------
toml_text = st.one_of(st.binary(max_size=200),
                      st.lists(st.sampled_from(['scene = "single"', 'scene = "nope"', "grid = 30", 'grid = "abc"',
                                                "radius = 0.7", "steps = 1", "radius = 0.1", "[fixed]", "[sweep]",
                                                "seeds = 1", "seeds = -1", "radius = [0.1, 0.9]", "grid = [30]",
                                                "t-end = nan", "= broken"]), max_size=7).map(
                          lambda ls: "\n".join(ls + ["[fixed]", "grid = 16", "radius = 0.2", "steps = 1"]).encode()))
# (the closing [fixed] table keeps a valid spec or config to one step on a tiny grid; a
# second [fixed] table is a TOML error, refused like any other)


@FUZZ
@given(toml_text, st.sampled_from(["config", "sweep"]))
def test_any_toml_file(tmp_path_factory, text, command):
    d = tmp_path_factory.mktemp("toml")
    f = d / "spec.toml"
    f.write_bytes(text)
    out = d / "out"
    args = (["run", "--config", f, "--check", "--out", out / "x.h5"] if command == "config"
            else ["sweep", f, "--out", out, "--workers", 1])
    rc, err = _run(args)
    _refused_or_ok(rc, err, out / "x.h5")


def test_a_sweep_spec_with_one_bad_point_is_refused_before_any_work(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('scene = "single"\nseeds = 1\n[fixed]\ngrid = 30\nsteps = 1\n[sweep]\nradius = [0.1, 0.7]\n')
    rc, err = _run(["sweep", spec, "--out", tmp_path / "out"])
    assert rc == 2 and "point single_radius0.7_s0: --radius" in err
    assert not (tmp_path / "out").exists()
    spec.write_text('scene = "single"\nseeds = 1\n[fixed]\ngrid = "abc"\n')
    rc, err = _run(["sweep", spec, "--out", tmp_path / "out"])
    assert rc == 2 and "--grid" in err and not (tmp_path / "out").exists()


@pytest.mark.parametrize("key, value", [("grid", "abc"), ("dt", "none"), ("method", 3), ("scene", "nope")])
def test_a_run_whose_parameters_were_altered_is_refused_on_resume(tmp_path, real_run, key, value):
    f = tmp_path / "run.h5"
    f.write_bytes(real_run.read_bytes())
    with h5py.File(f, "a") as h:
        h["parameters"].attrs[key] = value
    rc, err = _run(["run", "--resume", f, "--quiet"])
    _refused_or_ok(rc, err, record=False)
    assert rc == 2 and str(f) in err


@pytest.mark.parametrize("what", ["box", "initial"])
def test_resume_refuses_a_zeroed_box_or_initial_configuration(tmp_path, real_run, what):
    """A file cut short can read its box edges or its initial positions as zeros (found by
    test_any_hdf5_file: a pair file cut at 95 % resumed into a mesh of zero size and a
    traceback).  Resume says which is damaged, and of which file, in one line, exit 2 (the file's
    name was missing there; test_any_hdf5_file found that too)."""
    f = tmp_path / "run.h5"
    f.write_bytes(real_run.read_bytes())
    with h5py.File(f, "a") as h:
        if what == "box":
            h["particles/squirmers/box/edges"][...] = 0.0
        else:
            h["particles/squirmers/initial/position"][...] = 0.0
    rc, err = _run(["run", "--resume", f, "--quiet"])
    lines = _refused_or_ok(rc, err, record=False)
    assert rc == 2 and ("box is damaged" in err if what == "box" else "initial configuration is damaged" in err)
    assert str(f) in lines[0] and (what != "box" or "warning" not in err)  # the reader divided by the zero edges
