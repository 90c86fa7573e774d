"""The documentation site's sources (`make docs`): the repository's Markdown assembled into one folder
for mkdocs (`mkdocs.yml`), with the reference pages generated from the code so they cannot drift:

* ``reference/config.md`` — every sweep-file key from the pydantic models (type, default, rule, meaning);
* ``reference/cli.md`` — every command and option from the Typer app;
* ``reference/api.md`` — the Python API, rendered by mkdocstrings from the docstrings;
* ``index.md`` is the README; ``spec.md`` the SPEC: docs/spec.md, a copy of the project's shared
  SPEC (``../shared/SPEC.md``) that `make docs` refreshes where the checkout has it.

Files the pages point to outside docs/ (``../validation/law.png``) are copied beside them and the
links rewritten, so `mkdocs build --strict` checks every link.
"""
from __future__ import annotations

import re
import shutil
import types
import typing
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SPEC_SOURCE = ROOT.parent / "shared" / "SPEC.md"
TUTORIALS = ROOT / "examples"
API_MODULES = ("segdrop", "segdrop.inputs.schema", "segdrop.inputs.physical", "segdrop.analysis.observables",
               "segdrop.analysis.view", "segdrop.model.theory", "segdrop.studies.laboratory")


# ------------------------------------------------------------------ the config reference


def _type_name(annotation) -> str:
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is typing.Literal:
        return " \\| ".join(f"`{a}`" for a in args)
    if origin in (typing.Union, types.UnionType):
        names = [_type_name(a) for a in args if a is not type(None)]
        return " \\| ".join(names) + (" or none" if type(None) in args else "")
    if origin in (list, tuple):
        inner = [a for a in args if a is not Ellipsis]
        return f"list of {_type_name(inner[0])}" if inner else "list"
    if origin is dict:
        return "mapping"
    if isinstance(annotation, type):
        return {"str": "string", "float": "number", "int": "integer", "bool": "true/false"}.get(
            annotation.__name__, f"[{annotation.__name__}](#{annotation.__name__.lower()})")
    return str(annotation).replace("typing.", "")


def _rule(field) -> str:
    parts = []
    for item in field.metadata:
        for name, symbol in (("gt", ">"), ("ge", "≥"), ("lt", "<"), ("le", "≤")):
            value = getattr(item, name, None)
            if value is not None:
                parts.append(f"{symbol} {value:g}" if isinstance(value, float) else f"{symbol} {value}")
        for name in ("min_length", "max_length", "pattern"):
            value = getattr(item, name, None)
            if value is not None:
                parts.append(f"{name.replace('_', ' ')} `{value}`")
    return ", ".join(parts)


def _default(field) -> str:
    if field.is_required():
        return "required"
    value = field.get_default(call_default_factory=True)
    if hasattr(value, "model_dump"):
        return "see below"
    return f"`{value!r}`" if value not in (None, {}, [], ()) else "none"


def _model_table(model) -> list[str]:
    doc = " ".join((model.__doc__ or "").split())
    lines = [f"## {model.__name__}", "", doc, "", "| key | type | default | rule | meaning |", "|---|---|---|---|---|"]
    for name, field in model.model_fields.items():
        meaning = _escape(field.description or "")
        lines.append(f"| `{name}` | {_type_name(field.annotation)} | {_default(field)} | {_rule(field)} | {meaning} |")
    return lines + [""]


def config_reference() -> str:
    from ..inputs.schema import Case, Contact, InitialState, Kind, Numerics, PhysicalScales, Sweep
    from ..inputs.physical import Experiment, Fluid, ParticleType, Vessel

    lines = ["# Config reference", "",
             "Generated from the pydantic models (`segdrop/inputs/schema.py`, `segdrop/inputs/physical.py`) by `make docs`; the "
             "README's tables say the same in prose. A sweep file is a `Sweep`; `case` is a `Case`, `numerics` a "
             "`Numerics`, `experiment` an `Experiment`. Unknown keys are errors.", ""]
    for model in (Sweep, Case, Contact, InitialState, Kind, PhysicalScales, Numerics, Experiment, Fluid, ParticleType,
                  Vessel):
        lines += _model_table(model)
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ the CLI reference


def _escape(text: str) -> str:
    """Plain help text inside a Markdown table: no pipes, no angle brackets read as HTML."""
    return text.replace("|", "\\|").replace("<", "&lt;").replace(">", "&gt;")


def cli_reference() -> str:
    import click
    import typer  # noqa: F401  (typer.main below)
    import typer.main

    from .app import app

    root = typer.main.get_command(app)
    lines = ["# CLI reference", "", "Generated from the Typer app (`segdrop/cli/app.py`) by `make docs`; "
             "`segdrop COMMAND -h` prints the same.", ""]
    context = click.Context(root, info_name="segdrop")
    for name in sorted(root.list_commands(context)):
        command = root.get_command(context, name)
        if command is None or command.hidden:
            continue
        lines += [f"## `segdrop {name}`", "", _escape(" ".join((command.help or "").split())), ""]
        lines += ["| argument / option | meaning | default |", "|---|---|---|"]
        for param in command.params:
            if param.name == "help":
                continue
            names = ", ".join(f"`{o}`" for o in (param.opts + param.secondary_opts)) if \
                param.param_type_name == "option" else f"`{param.name.upper()}`"
            help_text = _escape(" ".join((getattr(param, "help", None) or "").split()))
            default = param.default
            shown = "" if default in (None, False, ()) or callable(default) else f"`{default}`"
            lines.append(f"| {names} | {help_text} | {shown} |")
        lines.append("")
    return "\n".join(lines) + "\n"


def api_reference() -> str:
    lines = ["# Python API", "", "Rendered from the docstrings by mkdocstrings. What a user imports is `segdrop.__all__`: "
             "`segdrop.load_sweep`, `segdrop.expand`, `segdrop.simulate`, `segdrop.run_sweep`, `segdrop.analyze`, "
             "`segdrop.reduce`, `segdrop.view`, `segdrop.Case`, `segdrop.Numerics`, …", ""]
    for module in API_MODULES:
        lines += [f"## `{module}`", "", f"::: {module}", "    options:", "      show_root_heading: false",
                  "      members_order: source", ""]
    return "\n".join(lines) + "\n"


def tutorials_page() -> str:
    import json

    lines = ["# Tutorials", "", "Notebooks under `examples/`, executed by `make test` (nbmake): each runs in under "
             "two minutes on 2 cores and asserts what it shows. Open them in JupyterLab from the repository "
             "(`.venv/bin/jupyter lab examples/` after `pip install jupyterlab`).", ""]
    for path in sorted(TUTORIALS.glob("*.ipynb")):
        cells = json.loads(path.read_text())["cells"]
        title = next((c["source"] for c in cells if c["cell_type"] == "markdown"), [""])
        title = "".join(title).splitlines()[0].lstrip("# ").strip() if title else path.stem
        lines += [f"* **{title}** — `examples/{path.name}`"]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ assembling


_OUTSIDE_LINK = re.compile(r"\]\(\.\./([^)#\s]+)\)")


def _copy_page(text: str, out: Path) -> str:
    """Copy the files a page links to outside docs/ (``](../x/y.png)``) into ``out`` and rewrite the links."""

    def move(match):
        target = ROOT / match.group(1)
        if not target.is_file():
            return match.group(0)
        destination = out / match.group(1)
        destination.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(target, destination)
        return f"]({match.group(1)})"

    return _OUTSIDE_LINK.sub(move, text)


def assemble(out: Path, refresh_spec: bool = False) -> Path:
    """Write the site's sources into ``out`` (emptied first) and return it. ``refresh_spec`` (`make docs`):
    first bring docs/spec.md up to date with the shared SPEC where the checkout has it."""
    out = Path(out)
    if out.exists():
        shutil.rmtree(out)
    (out / "reference").mkdir(parents=True)
    docs = ROOT / "docs"
    if refresh_spec and SPEC_SOURCE.is_file():  # keep the repository's copy current where the SPEC is at hand
        spec = SPEC_SOURCE.read_text()
        if not (docs / "spec.md").is_file() or (docs / "spec.md").read_text() != spec:
            (docs / "spec.md").write_text(spec)
    for page in sorted(docs.glob("*.md")):
        (out / page.name).write_text(_copy_page(page.read_text(), out))
    for asset in docs.glob("*.png"):
        shutil.copy2(asset, out / asset.name)
    readme = (ROOT / "README.md").read_text()
    readme = re.sub(r"\]\(docs/([^)]+)\)", r"](\1)", readme)
    (out / "index.md").write_text(readme)
    (out / "reference" / "config.md").write_text(config_reference())
    (out / "reference" / "cli.md").write_text(cli_reference())
    (out / "reference" / "api.md").write_text(api_reference())
    (out / "tutorials.md").write_text(tutorials_page())
    return out


if __name__ == "__main__":
    print(assemble(ROOT / "build" / "site-src", refresh_spec=True))
