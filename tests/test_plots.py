"""Figures (each kind is a real, run-dependent image), the XDMF side file (parsed back
against the HDF5 datasets) and the shared writer of eta figures."""

import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

from squirm.cli import main
from squirm.io import read


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("plots")
    files = {}
    for name, theta in (("a", 0.0), ("b", 1.2)):
        files[name] = d / f"{name}.h5"
        assert main(["run", "pair", "--grid", "40", "--radius", "0.08", "--steps", "3", "--alpha", "2",
                     "--save-fields", "1", "--quiet", "--out", str(files[name])]
                    + (["--distance", "2.8"] if theta else [])) == 0
    for name, n in (("rheo", "3"), ("rheo2", "5")):
        files[name] = d / f"{name}.h5"
        assert main(["run", "rheometer", "--n", n, "--grid", "40", "--radius", "0.08", "--steps", "3", "--quiet",
                     "--out", str(files[name])]) == 0
    return d, files


def _pixels(path):
    import matplotlib.image as mpimg

    return mpimg.imread(path)


@pytest.mark.parametrize("kind", ["field", "snapshot", "trajectories"])
def test_each_kind_is_a_nonempty_image_that_depends_on_the_run(runs, kind, capsys):
    d, files = runs
    imgs = []
    for name in ("a", "b"):
        out = d / f"{kind}_{name}"
        assert main(["plot", str(files[name]), "--kind", kind, "--out", str(out)]) == 0
        (png,) = out.glob("*.png")
        px = _pixels(png)
        assert px.shape[0] > 200 and px[..., :3].std() > 0.05  # not a blank canvas
        imgs.append(px)
    a, b = imgs
    assert a.shape != b.shape or np.abs(a - b).mean() > 1e-3  # two different runs, two different pictures


def test_eta_plot_of_a_rheometer_run(runs, capsys):
    d, files = runs
    imgs = []
    for name in ("rheo", "rheo2"):
        assert main(["plot", str(files[name]), "--kind", "eta", "--out", str(d / f"eta_{name}")]) == 0
        px = _pixels(d / f"eta_{name}" / "eta.png")
        assert px[..., :3].std() > 0.05
        imgs.append(px)
    assert imgs[0].shape != imgs[1].shape or np.abs(imgs[0] - imgs[1]).mean() > 1e-3
    assert main(["plot", str(files["a"]), "--kind", "eta"]) == 2  # no eta_app: one-line error
    assert "eta_app" in capsys.readouterr().err


def _data_item(el, base):
    """Evaluate an XDMF DataItem (HDF or HyperSlab of HDF) against the HDF5 files."""
    if el.get("ItemType") == "HyperSlab":
        sel, src = list(el)
        start, stride, count = np.array(sel.text.split(), int).reshape(3, -1)
        arr = _data_item(src, base)
        idx = tuple(slice(s, s + c * st, st) for s, st, c in zip(start, stride, count))
        out = arr[idx]
        dims = [int(x) for x in el.get("Dimensions").split()]
        assert out.size == np.prod(dims)
        return out.reshape(dims)
    assert el.get("Format") == "HDF"
    fname, path = el.text.strip().split(":")
    with h5py.File(base / fname, "r") as f:
        arr = f[path][()]
    assert list(arr.shape) == [int(x) for x in el.get("Dimensions").split()]
    return arr


def test_xdmf_side_file_reads_back_the_fields_and_particles(runs):
    d, files = runs
    path = files["a"]
    xml = path.with_suffix(".xdmf")
    data = read(path)
    root = ET.parse(xml).getroot()
    fields, particles = root.find("Domain").findall("Grid")
    grids = fields.findall("Grid")
    assert len(grids) == len(data["fields"]["velocity"]["step"]) == 3
    for k, g in enumerate(grids):
        assert float(g.find("Time").get("Value")) == data["fields"]["velocity"]["time"][k]
        tri = _data_item(g.find("Topology/DataItem"), d)
        xy = _data_item(g.find("Geometry/DataItem"), d)
        assert tri.max() < len(xy)
        for att in g.findall("Attribute"):
            vals = _data_item(list(att)[0], d)
            assert np.array_equal(vals, data["fields"][att.get("Name")]["value"][k])
    pgrids = particles.findall("Grid")
    for k, g in enumerate(pgrids):
        assert np.array_equal(_data_item(list(g.find("Geometry"))[0], d), data["position"]["value"][k])


@pytest.mark.parametrize("fmt", ["gif", "mp4"])
def test_animation_has_one_frame_per_configuration(runs, fmt, capsys):
    d, files = runs
    out = d / f"movie.{fmt}"
    assert main(["animate", str(files["a"]), "--out", str(out)]) == 0
    n = len(read(files["a"])["position"]["step"])  # 3 steps + the final configuration
    if fmt == "gif":
        from PIL import Image

        assert Image.open(out).n_frames == n == 4
    else:
        import imageio_ffmpeg

        assert imageio_ffmpeg.count_frames_and_secs(str(out))[0] == n
    assert main(["animate", str(files["a"]), "--out", str(d / "movie.avi")]) == 2
