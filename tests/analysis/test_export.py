"""Particle-file export (ASE extended XYZ, meshio VTU + ParaView series) and movies, read back with
the libraries that the visualisation tools use."""
import json

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

from segdrop.cli.app import app

runner = CliRunner()
CONFIG = """name: ex
case: {N0: 30, Re_d: 10, beta: 0.5, population: two_kinds}
numerics: {t_end: 0.3, output_every: 0.05}
seeds: 1
"""


@pytest.fixture(scope="module")
def trajectory(tmp_path_factory):
    root = tmp_path_factory.mktemp("export")
    config = root / "ex.yaml"
    config.write_text(CONFIG)
    assert runner.invoke(app, ["run", str(config), "--runs-dir", str(root / "runs")]).exit_code == 0
    (path,) = (root / "runs").glob("ex/*/seed-0.nc")
    return path


def test_extxyz_round_trip_with_ase(trajectory, tmp_path):
    from ase.io import read

    result = runner.invoke(app, ["export", str(trajectory), "--format", "xyz", "-o", str(tmp_path)])
    assert result.exit_code == 0, result.output
    images = read(tmp_path / "seed-0.extxyz", index=":")
    with xr.open_dataset(trajectory) as ds:
        assert len(images) == ds.sizes["time"]
        k = 3
        # ASE's extended XYZ writes floats as %16.8f: 1e-8 L (2.5e-7 d̄) is the file's precision
        np.testing.assert_allclose(images[k].positions, np.stack([ds[a].values[k] for a in "xyz"], axis=1), atol=6e-9)
        np.testing.assert_allclose(images[k].arrays["velocity"], np.stack([ds[a].values[k] for a in ("vx", "vy", "vz")], 1),
                                   atol=6e-9)
        np.testing.assert_allclose(images[k].arrays["diameter"], ds["diameter"].values * 0.04, atol=6e-9)
        np.testing.assert_array_equal(images[k].arrays["kind"], ds["kind"].values)
        assert images[k].info["time"] == pytest.approx(float(ds["time"][k]))
    assert set(np.unique(images[0].arrays["in_droplet"])) <= {0, 1} and images[0].info["P"] == 100.0


def test_vtu_series_round_trip_with_meshio(trajectory, tmp_path):
    import meshio

    result = runner.invoke(app, ["export", str(trajectory), "--format", "vtk", "--frames", "0:6:2", "-o", str(tmp_path)])
    assert result.exit_code == 0, result.output
    series = json.loads((tmp_path / "seed-0.vtu.series").read_text())
    assert [f["time"] for f in series["files"]] == pytest.approx([0.0, 0.1, 0.2])
    mesh = meshio.read(tmp_path / series["files"][1]["name"])
    with xr.open_dataset(trajectory) as ds:
        np.testing.assert_allclose(mesh.points, np.stack([ds[a].values[2] for a in "xyz"], axis=1))
        np.testing.assert_allclose(mesh.point_data["density"], ds["density"].values)
    assert mesh.point_data["velocity"].shape == (30, 3)


@pytest.mark.parametrize("frames", ["7:3", "1,99", "a:b"])
def test_bad_frame_selection_is_a_one_line_error(trajectory, tmp_path, frames):
    result = runner.invoke(app, ["export", str(trajectory), "--frames", frames, "-o", str(tmp_path / "x")])
    assert result.exit_code == 2 and result.stderr.count("\n") == 1 and "--frames" in result.stderr
    assert not (tmp_path / "x").exists() or not any((tmp_path / "x").iterdir())


def test_movie_falls_back_to_gif_without_ffmpeg_and_says_so(trajectory, tmp_path):
    import imageio.v2 as imageio

    try:
        import imageio_ffmpeg  # noqa: F401
        have_ffmpeg = True
    except ImportError:
        have_ffmpeg = False
    result = runner.invoke(app, ["movie", str(trajectory), "-o", str(tmp_path / "d.mp4"), "--frames", "0:7:2"])
    assert result.exit_code == 0, result.output
    path = tmp_path / ("d.mp4" if have_ffmpeg else "d.gif")
    assert path.is_file() and not list(tmp_path.glob("*.tmp*"))
    if not have_ffmpeg:
        assert "GIF" in result.stderr
        frames = imageio.mimread(path)
        assert len(frames) == 4 and frames[0].shape[2] >= 3
        assert np.std(frames[0]) > 0  # not a blank picture


def test_movie_writes_a_still_of_the_chosen_frames(trajectory, tmp_path):
    import imageio.v2 as imageio

    result = runner.invoke(app, ["movie", str(trajectory), "-o", str(tmp_path / "d.png"), "--frames", "0,3,6"])
    assert result.exit_code == 0, result.output
    image = imageio.imread(tmp_path / "d.png")
    assert image.shape[1] > 2 * image.shape[0] and np.std(image) > 0  # three panels side by side, not blank
    many = runner.invoke(app, ["movie", str(trajectory), "-o", str(tmp_path / "e.png"), "--frames", "0,1,2,3,4,5,6,0,1"])
    assert many.exit_code == 2 and "at most 8 frames" in many.output and not (tmp_path / "e.png").exists()


def test_a_walled_run_writes_its_wall_for_paraview_and_draws_it_in_the_view(tmp_path):
    """A run with a floor: the VTU export adds <stem>_walls.vtu, one quad on the plane around the run's extent, and
    the 3D view draws the wall in every frame, on the plane in the droplet's co-moving frame."""
    import meshio

    from segdrop.analysis.view import figure

    config = tmp_path / "w.yaml"
    config.write_text("name: w\ncase: {N0: 20, interaction: stokes, walls: [{point: [0, -3, 0], normal: [0, 2, 0]}]}\n"
                      "numerics: {t_end: 0.1, output_every: 0.05}\n")
    assert runner.invoke(app, ["run", str(config), "--runs-dir", str(tmp_path / "runs")]).exit_code == 0
    (path,) = (tmp_path / "runs").glob("w/*/seed-0.nc")
    out = tmp_path / "vtu"
    result = runner.invoke(app, ["export", str(path), "--format", "vtk", "-o", str(out)])
    assert result.exit_code == 0, result.output
    wall = meshio.read(out / "seed-0_walls.vtu")
    assert wall.cells[0].type == "quad" and wall.cells[0].data.shape == (1, 4)
    np.testing.assert_allclose(wall.points[:, 1], -3.0, atol=1e-12)  # on the plane y = −3
    with xr.open_dataset(path) as ds:
        assert np.ptp(wall.points[:, 0]) > np.ptp(ds["x"].values)  # wider than the run
        fig = figure(ds)
        walls = [trace for trace in fig.data if trace.name == "wall 0"]
        assert len(walls) == 1
        centre_y = [float(f.layout.title.text.split("y = ")[1].split()[0]) for f in fig.frames]
        for frame, yc in zip(fig.frames, centre_y):
            (patch,) = [t for t in frame.data if t.name == "wall 0"]
            np.testing.assert_allclose(np.asarray(patch.y) + yc, -3.0, atol=1e-3)  # co-moving: the plane minus the centre


def test_a_cylinder_vessel_is_written_for_paraview_and_drawn_in_the_view(tmp_path):
    """A run inside a cylinder: the walls file holds its side (quads) and its floor and lid (triangles), every point
    on the cylinder's surface; the 3D view draws it as one 'vessel' trace in every frame."""
    import meshio

    from segdrop.analysis.export import CYLINDER_SEGMENTS
    from segdrop.analysis.view import figure

    config = tmp_path / "c.yaml"
    config.write_text("name: c\ncase: {N0: 20, interaction: stokes, contact: {enabled: false}, "
                      "vessel: {shape: cylinder, radius: 1.5, height: 4.0, centre: [0, -0.5, 0]}}\n"
                      "numerics: {t_end: 0.05, output_every: 0.05}\n")
    assert runner.invoke(app, ["run", str(config), "--runs-dir", str(tmp_path / "runs")]).exit_code == 0
    (path,) = (tmp_path / "runs").glob("c/*/seed-0.nc")
    out = tmp_path / "vtu"
    assert runner.invoke(app, ["export", str(path), "--format", "vtk", "-o", str(out)]).exit_code == 0
    vessel = meshio.read(out / "seed-0_walls.vtu")
    kinds = {block.type: len(block.data) for block in vessel.cells}
    assert kinds == {"quad": CYLINDER_SEGMENTS, "triangle": 2 * CYLINDER_SEGMENTS}
    rim = vessel.points[:2 * CYLINDER_SEGMENTS]
    np.testing.assert_allclose(np.hypot(rim[:, 0], rim[:, 2]), 1.5, atol=1e-12)
    np.testing.assert_allclose(sorted(set(np.round(vessel.points[:, 1], 9))), [-2.5, 1.5])
    with xr.open_dataset(path) as ds:
        fig = figure(ds)
    assert [t.name for t in fig.data].count("vessel") == 1
    assert all([t.name for t in frame.data].count("vessel") == 1 for frame in fig.frames)
