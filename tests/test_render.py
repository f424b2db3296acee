"""`warpsph render`: pictures of real (small) runs, a PNG series and movies, on the CPU."""

import numpy as np
import pytest
from conftest import device, scene
from PIL import Image

from warpsph import Simulation, load_snapshot
from warpsph.cli import main
from warpsph.render import FRAME, reference_profile


@pytest.fixture(scope="module")
def collapse(tmp_path_factory):
    """The pressureless collapse (SI units, 3D) with 300 particles, to its first output time."""
    config = scene("pressureless_collapse", **{"initial.n_particles": 300, "run.end_time": 9.38e10})
    out = tmp_path_factory.mktemp("collapse")
    Simulation(config, device=device(), out=out).run(figure=False)
    return out


@pytest.fixture(scope="module")
def shock(tmp_path_factory):
    """The isothermal shock (1D, code units) to t = 2."""
    out = tmp_path_factory.mktemp("shock")
    Simulation(scene("isothermal_shock", **{"run.end_time": 2.0}), device=device(), out=out).run(figure=False)
    return out


def picture(path) -> np.ndarray:
    image = np.asarray(Image.open(path).convert("RGB"))
    assert image.shape == (FRAME[1], FRAME[0], 3)
    assert image.std() > 10  # not blank
    return image


def map_box(image) -> np.ndarray:
    """The map of a matplotlib picture: the rows and columns left of the colour bar (x < 610 of
    800) that are mostly not white (axes' text covers few pixels of a row)."""
    left = image[:, :610].astype(int)
    filled = left.sum(axis=2) < 600
    rows, cols = np.where(filled.mean(axis=1) > 0.5)[0], np.where(filled.mean(axis=0) > 0.5)[0]
    return left[rows.min():rows.max() + 1, cols.min():cols.max() + 1].sum(axis=2)


def test_snapshot_maps(collapse, tmp_path):
    """The column density of the collapsing cloud: brightest (inferno's top) at the centre of the
    map, where the cloud's centre is (measured 0.46 and 0.43 of the map's height and width from its
    corner; allowed 0.35 ... 0.65), and black in the corners, which no particle's kernel reaches
    (measured 0 of 765)."""
    snap = collapse / "snapshots" / "snap_00001.h5"
    assert main(["render", str(snap), "-o", str(tmp_path / "projection.png"), "--device", device()]) == 0
    brightness = map_box(picture(tmp_path / "projection.png"))
    row, col = np.unravel_index(np.argmax(brightness), brightness.shape)
    assert 0.35 < row / brightness.shape[0] < 0.65 and 0.35 < col / brightness.shape[1] < 0.65
    assert brightness.max() > 500 and max(brightness[0, 0], brightness[0, -1], brightness[-1, 0],
                                          brightness[-1, -1]) < 30
    assert main(["render", str(snap), "--kind", "slice", "--axis", "x", "--quantity", "speed", "--pixels", "64",
                 "--device", device()]) == 0
    picture(snap.with_suffix(".png"))


def test_run_folder_gives_a_png_per_snapshot_and_movies(collapse, tmp_path):
    assert main(["render", str(collapse), "--kind", "slice", "--pixels", "64", "--device", device()]) == 0
    assert sorted(p.name for p in (collapse / "pictures").iterdir()) == ["snap_00000.png", "snap_00001.png"]
    gif = tmp_path / "run.gif"
    assert main(["render", str(collapse), "-o", str(gif), "--pixels", "64", "--device", device()]) == 0
    assert Image.open(gif).n_frames == 2
    imageio = pytest.importorskip("imageio.v3")
    pytest.importorskip("imageio_ffmpeg")
    mp4 = tmp_path / "run.mp4"
    assert main(["render", str(collapse), "-o", str(mp4), "--pixels", "64", "--device", device()]) == 0
    assert imageio.imread(mp4, index=None).shape == (2, FRAME[1], FRAME[0], 3)


def test_1d_profile_with_the_exact_solution(shock, tmp_path):
    snap = load_snapshot(shock / "snapshots" / "snap_00001.h5")
    x = np.linspace(0.0, 120.0, 7)
    exact = reference_profile(snap, x)
    assert set(exact) == {"density", "speed", "pressure"} and np.all((exact["density"] >= 1) & (exact["density"] <= 2))
    assert main(["render", snap.path, "-o", str(tmp_path / "profile.png"), "--device", device()]) == 0
    picture(tmp_path / "profile.png")


@pytest.mark.parametrize("args, message", [
    (["--kind", "volume"], "a 1D run has no volume picture"),
    (["--quantity", "entropy"], "quantity 'entropy' is unknown"),
    (["--axis", "x"], "a 1D run is drawn in its own plane"),
    (["-o", "picture.jpg"], "a snapshot gives a .png"),
])
def test_bad_choices_are_one_line_errors(shock, tmp_path, capsys, args, message):
    snap = shock / "snapshots" / "snap_00001.h5"
    assert main(["render", str(snap), "-o", str(tmp_path / "x.png"), *args]) == 2
    assert message in capsys.readouterr().err and not (tmp_path / "x.png").exists()


@pytest.mark.parametrize("kind", ["spheres", "volume"])
def test_pyvista_renders(collapse, tmp_path, kind):
    png = tmp_path / f"{kind}.png"
    assert main(["render", str(collapse / "snapshots" / "snap_00001.h5"), "-o", str(png), "--kind", kind,
                 "--device", device()]) == 0
    picture(png)


def test_the_volume_render_shows_the_dense_centre(collapse, tmp_path):
    """The transfer function keeps the outskirts nearly clear: the middle of the picture, where the
    centre of the cloud is, is brighter than a point halfway out to the cloud's edge."""
    png = tmp_path / "volume.png"
    assert main(["render", str(collapse / "snapshots" / "snap_00001.h5"), "-o", str(png), "--kind", "volume",
                 "--device", device()]) == 0
    brightness = picture(png).astype(float).sum(axis=2)
    rows, columns = brightness.shape
    centre = brightness[rows // 2 - 10:rows // 2 + 10, columns // 2 - 10:columns // 2 + 10].mean()
    halfway = brightness[rows // 2 - 10:rows // 2 + 10, columns // 2 + 100:columns // 2 + 120].mean()
    assert centre > 1.3 * halfway
