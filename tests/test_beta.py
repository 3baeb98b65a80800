"""Pushers and pullers: the second squirming mode ``beta`` in every method and scene.

Exact statements used (docs/physics.md#pushers-and-pullers---beta):
* a lone squirmer's speed is alpha/2 and its rotation 0 in an unbounded fluid for every beta;
* in the biperiodic box the configuration (one squirmer, its lattice of images, the
  mode-2 slip) is invariant under the point reflection about its centre, which reverses
  a velocity, so mode 2 adds no velocity at all: speed and transverse velocity do not
  depend on beta (a rotation may, and does: the images' vorticity);
* the exterior field of mode 2 is ``exact_exterior`` (a stresslet and a quadrupole);
* a mirror image of a configuration (``y -> 1 - y``, ``theta -> -theta``) moves as the
  mirror image of its motion.
"""

import numpy as np
import pytest

from squirm.cli import main
from squirm.geometry import Box, Particles
from squirm.io import read, rewrite_prefix
from squirm.scenes import Common, build_method
from squirm.studies.convergence import exterior_l2


def _velocity(tmp_path, *args):
    out = tmp_path / "b.h5"
    assert main(["run", *args, "--steps", "1", "--quiet", "--out", str(out), "--overwrite"]) == 0
    d = read(out)
    return d["velocity"]["value"][0], d["angular_velocity"]["value"][0], d["parameters"]


def test_speed_in_the_biperiodic_box_does_not_depend_on_beta(tmp_path):
    """cutfem, R = 0.05, grid 100 (R/dx 5), off every mesh symmetry (position and angle),
    beta = -2, 0, 2: the velocity moves by < 1e-3 of alpha/2 (measured 2.6e-4; 7.2e-3 at
    R/dx 2.5, and +-2 agree to 2e-5 at R/dx 7.5: a discretisation error that converges away)."""
    base = ["single", "--grid", "100", "--position", "0.5071,0.4932", "--theta", "0.3"]
    v0, _, _ = _velocity(tmp_path, *base)
    for beta in (-2.0, 2.0):
        v, _, par = _velocity(tmp_path, *base, "--beta", str(beta))
        assert par["beta"] == beta
        assert np.abs(v - v0).max() / 0.5 < 1e-3, (beta, v, v0)


@pytest.mark.parametrize("method, grids, factor", [("cutfem", (50, 100), 1.6), ("penalty", (100, 200), 1.4),
                                                   ("lagrange", (100, 200), 1.4)])
def test_the_rotation_a_puller_gets_in_the_biperiodic_box_is_a_discretisation_error(tmp_path, method, grids, factor):
    """In the square biperiodic box the images' stresslet vorticity, ~ sin 2(phi - theta)/r^2,
    sums to zero over the lattice (a quarter turn of the lattice reverses each term), so a
    lone puller does not rotate.  R = 0.1, beta = 2, off the mesh symmetries: |omega| falls
    with the grid in every method.  Measured |omega| at R/dx 5 / 10 / 20 / 40: cutfem 2.1e-3 /
    1.1e-3 / 2.7e-4 / 6.7e-5 (second order from R/dx 10); penalty - / 1.71 / 1.06 / 0.61 and
    lagrange - / 0.55 / 0.33 / 0.17 (order 0.7-1: the paper's methods spin a puller at
    8 % and 3 % of alpha beta / R at R/dx 10; docs/physics.md#pushers-and-pullers---beta)."""
    base = ["single", "--radius", "0.1", "--method", method, "--beta", "2", "--position", "0.5071,0.4932",
            "--theta", "0.3"]
    w = [abs(_velocity(tmp_path, *base, "--grid", str(g))[1][0]) for g in grids]
    assert w[1] < w[0] / factor, w
    if method == "cutfem":
        assert w[1] < 1e-4 * 2 * 1.0 / 0.1, w  # 1e-4 of alpha beta / R


def test_exterior_field_of_a_puller_converges_to_the_closed_form():
    """cutfem, R = 0.05, beta = 2, centred: the vertex velocities on 2R < r < 5R against
    ``exact_exterior`` (mode 1 + mode 2) less a smooth quadratic background (the images,
    ``convergence.exterior_l2``): the error falls with the grid and at grid 100 is below 2 %
    (measured 2.8 / 1.5 / 1.3 % at grids 50 / 100 / 200, the last the images beyond the fit),
    against 550 % for the mode-1 field alone, so the mode-2 closed form is what is matched."""
    R, beta = 0.05, 2.0
    errs, errs1 = [], []
    for g in (50, 100):
        m = build_method(Box(), Common(grid=g, radius=R))
        s = m.solve(Particles([[0.5, 0.5]], 0.0, 1.0, R, beta=beta))
        errs.append(exterior_l2(m, s, R, beta))
        errs1.append(exterior_l2(m, s, R, 0.0))
    assert errs[1] < errs[0] and errs[1] < 0.02, errs
    assert min(errs1) > 1.0, errs1


@pytest.mark.parametrize("method", ["cutfem", "penalty"])
def test_a_mirrored_configuration_moves_as_the_mirror_image(tmp_path, method):
    """A closed box (no-slip walls all round), crisscross mesh (mapped to itself by y -> 1 - y):
    a squirmer at (0.43, 2R) tilted by +0.4 against its mirror at (0.43, 1 - 2R) tilted by
    -0.4, beta = 2: (vx, vy, omega) -> (vx, -vy, -omega) to 1e-3 of |v| and |omega|.  Not to
    round-off: the cut elements' sub-triangles are not mirror symmetric, so even beta = 0
    mirrors only to 4.5e-4 in omega and 3.5e-5 in v (cutfem, measured); beta = 2 to 2e-4 and
    3e-4.  A wrong sign in either mode would break it by O(1)."""
    R = 0.05
    common = ["single", "--boundary", "walls", "--method", method, "--grid", "60", "--mesh", "crisscross",
              "--radius", str(R)]
    va, wa, _ = _velocity(tmp_path, *common, "--position", f"0.43,{2 * R}", "--theta", "0.4", "--beta", "2")
    vb, wb, _ = _velocity(tmp_path, *common, "--position", f"0.43,{1 - 2 * R}", "--theta", "-0.4", "--beta", "2")
    assert np.abs(va[0] - [vb[0, 0], -vb[0, 1]]).max() < 1e-3 * np.linalg.norm(va[0])
    assert abs(wa[0] + wb[0]) < 1e-3 * abs(wa[0])
    v0, _, _ = _velocity(tmp_path, *common, "--position", f"0.43,{2 * R}", "--theta", "0.4")
    assert np.abs(va[0] - v0[0]).max() > 1e-3  # beta matters here: the check is not of a neutral squirmer


def test_beta_passes_through_config_files_sweeps_and_resume(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text('scene = "wall"\nbeta = -2.0\ngrid = 40\nsteps = 4\nradius = 0.08\n')
    out = tmp_path / "w.h5"
    assert main(["run", "--config", str(cfg), "--quiet", "--out", str(out)]) == 0
    whole = read(out)
    assert whole["parameters"]["beta"] == -2.0
    rewrite_prefix(out, 2)
    assert main(["run", "--resume", str(out), "--quiet"]) == 0
    again = read(out)
    assert again["parameters"]["beta"] == -2.0
    assert np.array_equal(again["position"]["value"], whole["position"]["value"])  # bit-exact continuation
    spec = tmp_path / "s.toml"
    spec.write_text('scene = "wall"\nseeds = 1\n[fixed]\ngrid = 40\nradius = 0.08\nsteps = 1\n'
                    '[sweep]\nbeta = [-2.0, 2.0]\n')
    assert main(["sweep", str(spec), "--workers", "1", "--out", str(tmp_path / "sw")]) == 0
    files = sorted((tmp_path / "sw").glob("*.h5"))
    assert [read(f)["parameters"]["beta"] for f in files] == [-2.0, 2.0]
    w = [read(f)["velocity"]["value"][0, 0, 1] for f in files]
    assert w[0] != w[1]


def test_viscosity_takes_beta_as_a_sweep_axis(tmp_path, capsys):
    """`squirm viscosity --beta -2,0,2 --fractions 0.1` at reduced settings: one passive run and
    three active ones per seed, all from one initial configuration, in the table by beta."""
    out = tmp_path / "v"
    assert main(["viscosity", "--beta", "-2,0,2", "--fractions", "0.1", "--grid", "32", "--radius", "0.08",
                 "--t-end", "0.02", "--dt", "0.01", "--workers", "2", "--out", str(out)]) == 0
    names = sorted(p.name for p in out.glob("*.h5"))
    assert names == sorted(f"rheometer_0.100_{k}_s0.h5" for k in ("active_b-2", "active", "active_b2", "passive"))
    x0 = {n: read(out / n)["position"]["value"][0] for n in names}
    assert all(np.array_equal(x, x0[names[0]]) for x in x0.values())
    assert {n: read(out / n)["parameters"]["beta"] for n in names}["rheometer_0.100_active_b2_s0.h5"] == 2.0
    text = capsys.readouterr().out
    for lab in ("active_b-2", "active_b2", "passive"):
        assert lab in text


@pytest.mark.parametrize("args", [["--beta", "nan"], ["--beta", "11"]])
def test_bad_beta_is_one_line(tmp_path, capsys, args):
    assert main(["run", "single", *args, "--out", str(tmp_path / "x.h5")]) == 2
    assert "--beta" in capsys.readouterr().err
    assert main(["viscosity", "--beta", "1,1", "--out", str(tmp_path / "v")]) == 2


def test_grid_auto_reads_the_beta_rows(tmp_path, capsys):
    """|beta| <= 2: the grid is chosen from the beta rows (no warning); beyond, there is no
    measured promise: one line naming --grid and the grid of the |beta| = 2 rows."""
    assert main(["run", "pair", "--beta", "2", "--check", "--out", str(tmp_path / "x.h5")]) == 0
    out = capsys.readouterr()
    assert "beta 2:" in out.out and "warning" not in out.err
    assert main(["run", "pair", "--beta", "3", "--check", "--out", str(tmp_path / "x.h5")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--grid" in err[0] and "|beta| <= 2" in err[0]
    assert main(["run", "pair", "--beta", "3", "--grid", "100", "--check", "--out", str(tmp_path / "x.h5")]) == 0
