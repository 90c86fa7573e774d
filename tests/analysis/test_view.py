"""The interactive 3D view (segdrop.analysis.view, `segdrop view`): the page is self-contained and its particle
data equal the trajectory's. No headless browser can be installed here (Playwright's Chromium comes
from a CDN this CI cannot reach), so the page's structure and data are checked instead: the plotly
figure is read back out of the HTML exactly as the browser would receive it."""
from __future__ import annotations

import base64
import json
import re
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("plotly")


def _decode(value):
    """A plotly JSON array: a list, or (plotly >= 6) {"dtype": "f8", "bdata": base64, "shape": ...}."""
    if isinstance(value, dict) and "bdata" in value:
        array = np.frombuffer(base64.b64decode(value["bdata"]), dtype=np.dtype(value["dtype"]))
        return array.reshape([int(n) for n in str(value["shape"]).split(",")]) if "shape" in value else array
    return np.asarray(value)


def _call_arguments(html: str, function: str) -> list:
    """The JSON arguments of the first ``Plotly.<function>(...)`` call in the page."""
    start = html.index(f"Plotly.{function}(") + len(f"Plotly.{function}(")
    decoder = json.JSONDecoder()
    args, pos = [], start
    while html[pos] != ")":
        if html[pos] in ", \n":
            pos += 1
            continue
        if html[pos] == "'":  # the div id, single-quoted in the addFrames call
            end = html.index("'", pos + 1)
            args.append(html[pos + 1:end])
            pos = end + 1
            continue
        value, pos = decoder.raw_decode(html, pos)
        args.append(value)
    return args


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    from segdrop.inputs.sweep import parse_sweep
    from segdrop.run.runner import run_sweep

    root = tmp_path_factory.mktemp("view")
    sweep = parse_sweep("name: v\ncase: {N0: 40, beta: 0.3, Re_d: 5}\nnumerics: {t_end: 0.2, output_every: 0.05}\n")
    run_sweep(sweep, root / "runs")
    (path,) = sorted((root / "runs").rglob("seed-0.nc"))
    return path


def test_view_html_holds_the_trajectory(run_file, tmp_path):
    from segdrop.analysis.observables import droplet_centre
    from segdrop.io.trajectory import read_trajectory

    out = tmp_path / "droplet.html"
    proc = subprocess.run([sys.executable, "-m", "segdrop", "view", str(run_file), "-o", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    html = out.read_text()
    # self-contained: plotly.js inline (megabytes of it), no script fetched from the network
    assert not re.findall(r"<script[^>]*src=\"https?:", html)
    assert len(html) > 1_000_000 and "Plotly.newPlot" in html
    _, data, layout, *_ = _call_arguments(html, "newPlot")
    _, frames = _call_arguments(html, "addFrames")
    with read_trajectory(run_file) as ds:
        positions = np.stack([ds[k].values for k in ("x", "y", "z")], axis=-1)
        kind = ds["kind"].values
    centres, _ = droplet_centre(positions)
    assert len(frames) == positions.shape[0]
    for k, frame in enumerate(frames):
        trace = frame["data"][0]
        got = np.stack([_decode(trace[a]) for a in "xyz"], axis=-1)
        assert np.allclose(got, positions[k] - centres[k], rtol=0, atol=1e-12), k
    # particles coloured by kind: two colours, split as the kinds are
    colours = np.asarray(data[0]["marker"]["color"])
    assert len(set(colours)) == 2 and np.array_equal(colours == colours[0], kind == kind[0])
    # the droplet sphere is drawn, the slider has a step per frame
    assert data[1]["type"] == "mesh3d"
    assert len(layout["sliders"][0]["steps"]) == len(frames)


def test_view_in_a_notebook_returns_a_figure(run_file):
    import segdrop

    fig = segdrop.view(run_file, frames="0,2", colour="density")
    assert len(fig.frames) == 2
    assert fig.data[0].marker.colorscale is not None


@pytest.mark.parametrize("args,pattern", [
    (["--colour", "red"], "--colour: must be one of kind, density"),
    (["-o", "x.txt"], "--out: must end in .html"),
    (["--units", "physical"], "--units physical: .* has no physical scales"),
    (["--frames", "99"], "frame"),
])
def test_view_bad_options_exit_2(run_file, tmp_path, args, pattern):
    proc = subprocess.run([sys.executable, "-m", "segdrop", "view", str(run_file), *args],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2 and re.search(pattern, proc.stderr), proc.stderr
    assert "Traceback" not in proc.stderr
    assert not list(tmp_path.glob("*.html*"))
