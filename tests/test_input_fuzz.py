"""Property-based: any value of the scene options, on the command line or in a
--config file, is either refused with one line and exit code 2 (no traceback,
no output file), or accepted and runs one step."""

import contextlib
import io
import json
import math

from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from squirm.cli import main
from squirm.io import read

numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-1.0, 1.0),
                    st.integers(-3, 3), st.sampled_from([0.0, 1e-12, 1e300, -0.0]))
# (valid values, anything): a drawn option takes a valid value 70 % of the time
OPTIONS = {
    "grid": (st.integers(16, 40), st.one_of(st.integers(-10, 7), st.just(10**9), st.text(max_size=3))),
    "radius": (st.floats(0.06, 0.2), st.one_of(st.floats(-0.1, 0.6), numbers)),
    "alpha": (st.floats(-2, 2), numbers),
    "eps": (st.sampled_from([1e-1, 1e-3, 1e-8]), st.one_of(st.sampled_from([1e-11, 2.0]), numbers)),
    "dt": (st.floats(1e-4, 0.05), numbers),
    "steps": (st.integers(1, 2), st.one_of(st.integers(-2, 0), st.just(10**9))),
    "t-end": (st.floats(1e-3, 0.02), numbers),
    "method": (st.sampled_from(["cutfem", "penalty", "lagrange"]), st.sampled_from(["magic", ""])),
    "element": (st.sampled_from(["auto", "p2", "mini"]), st.just("q9")),
    "integrator": (st.sampled_from(["euler", "ab2", "rk2"]), st.just("rk9")),
    "mesh": (st.sampled_from(["diagonal", "crisscross"]), st.just("hex")),
    "seed": (st.integers(0, 5), st.one_of(st.integers(-5, -1), st.just(2**70))),
    "contact": (st.sampled_from(["osqp", "uzawa"]), st.just("gurobi")),
}
SCENES = {
    "single": {"position": (st.sampled_from(["0.5,0.5", "0.1,0.9"]), st.sampled_from(["2,2", "a,b", "0.5", "nan,0.5"])),
               "theta": (st.floats(-7, 7), numbers)},
    "pair": {"distance": (st.floats(2.6, 5), st.one_of(st.floats(-1, 2.5), numbers))},
    "wall": {"distance": (st.floats(1.6, 5), st.one_of(st.floats(-1, 1.5), numbers)),
             "theta": (st.floats(-7, 7), numbers)},
}
SLOW = {"grid": 24, "radius": 0.12, "steps": 1}  # defaults that keep an accepted run cheap


def _options(draw, scene):
    chosen = dict(SLOW)
    for k, (good, anything) in {**OPTIONS, **SCENES[scene]}.items():
        if draw(st.integers(0, 9)) < 3:
            chosen[k] = draw(good) if draw(st.integers(0, 9)) < 7 else draw(anything)
    t, dt = chosen.get("t-end"), chosen.get("dt", 0.005)
    if all(isinstance(v, (int, float)) and math.isfinite(v) and v > 0 for v in (t, dt)) and t / dt > 3:
        chosen["t-end"] = 2 * dt  # --t-end overrides --steps: keep an accepted run to a few steps
    return chosen


@st.composite
def invocation(draw):
    scene = draw(st.sampled_from(sorted(SCENES)))
    return scene, _options(draw, scene)


def _run(args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(args)
    return rc, err.getvalue()


def _check(rc, err, path):
    event("accepted" if rc == 0 else "refused")
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith("squirm: warning")]
    assert "Traceback" not in err
    if rc == 2:
        assert len(lines) == 1 and lines[0].startswith("squirm: error: "), err
        assert not path.exists()
    else:
        assert rc == 0, err
        assert read(path)["complete_steps"] >= 1


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(invocation())
def test_command_line_values(tmp_path_factory, inv):
    scene, opts = inv
    path = tmp_path_factory.mktemp("fuzz") / "x.h5"
    args = ["run", scene, "--quiet", "--out", str(path)]
    for k, v in opts.items():
        if v is not None:
            args += [f"--{k}", str(v)]
    _check(*_run(args), path)


def _toml(v):
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)  # a JSON string is a TOML basic string
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    return str(v)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(invocation(), st.sampled_from([None, "gird", "radus", "t_end", "bogus-key"]))
def test_config_file_values(tmp_path_factory, inv, extra):
    scene, opts = inv
    d = tmp_path_factory.mktemp("cfg")
    path = d / "x.h5"
    lines = [f'scene = "{scene}"', f'out = "{path}"', "quiet = true"]
    lines += [f"{k} = {_toml(v)}" for k, v in opts.items() if v is not None]
    if extra and extra.replace("_", "-") not in opts:
        dt = opts.get("dt", 0.005)
        ok = isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0
        lines.append(f"{extra} = {2 * dt if ok else 1}")  # a valid t_end: two steps, so an accepted run stays short
    cfg = d / "c.toml"
    cfg.write_text("\n".join(lines) + "\n")
    rc, err = _run(["run", "--config", str(cfg)])
    _check(rc, err, path)
    if extra in ("gird", "radus", "bogus-key"):
        assert rc == 2 and extra in err
