"""The documentation site: assembled from the repository (segdrop/cli/docgen.py) and built by mkdocs with
warnings as errors — what `make docs` does; the generated reference pages hold every config key and
every CLI command, so they cannot drift from the code."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

pytest.importorskip("mkdocs")
pytest.importorskip("mkdocstrings")

ROOT = Path(__file__).resolve().parents[2]


def test_reference_pages_cover_the_schema_and_the_cli():
    from segdrop.inputs.schema import Case, Numerics, Sweep
    from segdrop.cli.docgen import cli_reference, config_reference
    from segdrop.inputs.physical import Experiment

    config = config_reference()
    for model in (Sweep, Case, Numerics, Experiment):
        assert f"## {model.__name__}" in config
        for field in model.model_fields:
            assert f"| `{field}` |" in config, (model.__name__, field)
    cli = cli_reference()
    for command in ("run", "plan", "validate", "view", "experiments", "export", "unlock", "analyze"):
        assert f"## `segdrop {command}`" in cli, command
    assert "`--units`" in cli and "&lt;k&gt;" in cli  # options listed, angle brackets escaped


def build_site(tmp_path, extra_page: str | None = None):
    """Assemble the sources and build them as `make docs` does: strict, at mkdocs's own log level (`-q` would
    hide every warning from --strict's count: a page with a broken cross-reference passed here while `make
    docs` failed). Returns (exit code, the WARNING/ERROR lines, the whole log)."""
    from segdrop.cli.docgen import assemble

    source = assemble(tmp_path / "site-src")
    if extra_page is not None:
        (source / "extra.md").write_text(extra_page)
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    config["docs_dir"] = str(source)
    config["site_dir"] = str(tmp_path / "site")
    config["plugins"][1]["mkdocstrings"]["handlers"]["python"]["paths"] = [str(ROOT)]
    (tmp_path / "mkdocs.yml").write_text(yaml.safe_dump(config, allow_unicode=True))
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(tmp_path / "mkdocs.yml")],
                          capture_output=True, text=True, env={"NO_MKDOCS_2_WARNING": "1", "PATH": "/usr/bin:/bin",
                                                               "HOME": str(tmp_path)})
    log = proc.stdout + proc.stderr
    return proc.returncode, [line for line in log.splitlines() if line.startswith(("WARNING", "ERROR"))], log


@pytest.fixture(scope="module")
def built_site(tmp_path_factory):
    root = tmp_path_factory.mktemp("docs")
    return root, *build_site(root)


def test_site_builds_strict(built_site):
    tmp_path, code, warnings, log = built_site
    assert code == 0 and not warnings, (warnings or log.splitlines())[-30:]
    site = tmp_path / "site"
    for page in ("index.html", "reference/config/index.html", "reference/cli/index.html", "reference/api/index.html",
                 "experiments/index.html", "tutorials/index.html"):
        assert (site / page).is_file(), page
    api = (site / "reference/api/index.html").read_text()
    assert "simulate" in api and "parse_quantity" in api  # rendered from the docstrings


def test_a_broken_cross_reference_fails_the_build(tmp_path):
    """The check above can fail: the kind of text that broke `make docs` (`[...] [y; σ]` read as a reference
    link) makes the same build exit non-zero with a warning naming it."""
    code, warnings, _ = build_site(tmp_path, "# Extra\n\nThe system [A, B; C, D] [y; σ] = [b; c].\n")
    assert code != 0 and any("y; σ" in line for line in warnings), warnings


def test_a_docs_page_renders_in_a_real_browser_offline(built_site, browser):
    """The built site's front page and API page in headless Chromium: they render their headings and the
    rendered docstrings, with no console error and nothing fetched from the network (the theme's web fonts are
    off: `theme.font: false`), so the site works from a folder or an intranet."""
    from conftest import open_offline

    tmp_path, code, _, _ = built_site
    assert code == 0
    for page_path, expected in (("index.html", "segdrop"), ("reference/api/index.html", "simulate")):
        page, outside, errors = open_offline(browser, (tmp_path / "site" / page_path).as_uri())
        page.wait_for_load_state("load")
        assert expected in page.locator("article h1").first.inner_text() + page.locator("article").inner_text()
        assert page.locator("article h1").first.is_visible()
        assert not outside, outside
        assert not errors, errors
        page.close()
