"""The interactive 3D view (segdrop.analysis.view, `segdrop view`): the page is self-contained and its particle
data equal the trajectory's — the plotly figure read back out of the HTML exactly as the browser receives it —
and, in a real headless Chromium (Debian's, driven by Playwright; skipped with the reason where it is
missing), the WebGL scene draws, the slider and play button work, nothing is fetched and nothing errs."""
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
        got = np.full(positions.shape[1:], np.nan)
        for trace in frame["data"]:  # a trace per kind, each with its particles' indices
            got[_decode(trace["customdata"]).astype(int)] = np.stack([_decode(trace[a]) for a in "xyz"], axis=-1)
        assert np.allclose(got, positions[k] - centres[k], rtol=0, atol=1e-12), k
    # particles coloured by kind: a legend entry per kind, named by its label, each in its own colour
    with read_trajectory(run_file) as ds:
        labels = ds["kind"].attrs["flag_meanings"].split()
    particles = [trace for trace in data if trace["type"] == "scatter3d"]
    assert [trace["name"] for trace in particles] == labels and len(labels) == 2
    assert len({trace["marker"]["color"] for trace in particles}) == 2
    for j, trace in enumerate(particles):
        assert np.array_equal(np.sort(_decode(trace["customdata"]).astype(int)), np.flatnonzero(kind == j))
    # the droplet sphere is drawn, the slider has a step per frame
    assert data[-1]["type"] == "mesh3d"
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


def _pixels_of(png: bytes, colour: str, rows: slice, tolerance: int = 60) -> int:
    """Pixels of a screenshot's ``rows`` within ``tolerance`` (per channel) of a #rrggbb colour (the markers are
    drawn at opacity 0.9 over the scene's background)."""
    import io

    from PIL import Image

    image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)[rows]
    target = np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)])
    return int(np.sum(np.all(np.abs(image - target) <= tolerance, axis=-1)))


def test_the_page_in_a_real_browser_draws_plays_and_fetches_nothing(run_file, tmp_path, browser):
    """`segdrop view`'s page opened in headless Chromium: the WebGL scene draws the particles in their kinds'
    colours (a screenshot's pixels), the legend names each kind, the slider and the play button change the
    frame, no console error, nothing fetched from the network."""
    from conftest import open_offline

    from segdrop.analysis.view import KIND_COLOURS

    out = tmp_path / "droplet.html"
    subprocess.run([sys.executable, "-m", "segdrop", "view", str(run_file), "-o", str(out)], check=True)
    page, outside, errors = open_offline(browser, out.as_uri())
    page.wait_for_function("() => { const g = document.querySelector('.js-plotly-plot');"
                           " return g && g._fullLayout && document.querySelector('.gl-container canvas'); }")
    page.wait_for_timeout(1500)  # the first WebGL draw
    shot = page.screenshot()
    (tmp_path / "view.png").write_bytes(shot)
    assert not errors, errors
    assert not outside, outside
    # both kinds drawn by WebGL: markers of each kind's colour in the scene (below the legend, above the slider)
    scene = slice(130, 600)
    assert _pixels_of(shot, KIND_COLOURS[0], scene) > 100 and _pixels_of(shot, KIND_COLOURS[1], scene) > 100
    assert _pixels_of(shot, KIND_COLOURS[2], scene) < 10  # and not a colour that no kind has
    legend = page.eval_on_selector_all(".legend .legendtext", "nodes => nodes.map(n => n.textContent)")
    with __import__("segdrop").read_trajectory(run_file) as ds:
        labels = ds["kind"].attrs["flag_meanings"].split()
    assert legend[:len(labels)] == labels
    title = "() => document.querySelector('.gtitle').textContent"
    first = page.evaluate(title)
    state = "() => { const g = document.querySelector('.js-plotly-plot'); return Array.from(g._fullData[0].x).slice(0, 3); }"
    x_first = page.evaluate(state)
    assert len(x_first) == 3 and all(isinstance(v, float) for v in x_first)
    # the slider: a click at the end of its rail shows the last frame
    rail = page.locator(".slider-rail-rect").bounding_box()
    page.mouse.click(rail["x"] + rail["width"] - 2, rail["y"] + rail["height"] / 2)
    page.wait_for_timeout(800)
    last = page.evaluate(title)
    assert last != first and page.evaluate(state) != x_first
    # back to the start by the slider, then the play button runs the frames forward
    page.mouse.click(rail["x"] + 2, rail["y"] + rail["height"] / 2)
    page.wait_for_timeout(800)
    assert page.evaluate(title) == first
    page.locator(".updatemenu-button").first.click()
    page.wait_for_timeout(2000)
    assert page.evaluate(title) != first
    assert not errors, errors


def test_a_cylinder_vessel_in_a_real_browser_is_drawn_without_errors(tmp_path, browser):
    """A run inside a cylinder: its page opened in headless Chromium draws the scene with the vessel's trace in the
    legend, with no console error and nothing fetched; the slider still moves the frames (the vessel moves with
    the co-moving frame)."""
    from conftest import open_offline

    from segdrop.inputs.sweep import parse_sweep
    from segdrop.run.runner import run_sweep

    sweep = parse_sweep("name: c\ncase: {N0: 20, interaction: stokes, contact: {enabled: false}, "
                        "vessel: {shape: cylinder, radius: 1.5, height: 4.0}}\nnumerics: {t_end: 0.1, output_every: 0.05}\n")
    run_sweep(sweep, tmp_path / "runs")
    (run,) = sorted((tmp_path / "runs").rglob("seed-0.nc"))
    out = tmp_path / "cylinder.html"
    subprocess.run([sys.executable, "-m", "segdrop", "view", str(run), "-o", str(out)], check=True)
    page, outside, errors = open_offline(browser, out.as_uri())
    page.wait_for_function("() => { const g = document.querySelector('.js-plotly-plot');"
                           " return g && g._fullLayout && document.querySelector('.gl-container canvas'); }")
    page.wait_for_timeout(1500)
    legend = page.eval_on_selector_all(".legend .legendtext", "nodes => nodes.map(n => n.textContent)")
    assert "vessel" in legend, legend
    title = "() => document.querySelector('.gtitle').textContent"
    first = page.evaluate(title)
    rail = page.locator(".slider-rail-rect").bounding_box()
    page.mouse.click(rail["x"] + rail["width"] - 2, rail["y"] + rail["height"] / 2)
    page.wait_for_timeout(800)
    assert page.evaluate(title) != first
    assert not errors, errors
    assert not outside, outside
