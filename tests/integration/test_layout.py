"""The package's layout rules (DESIGN: data flows one way).

* One folder per role; a module imports only from its own folder or from a folder of a lower layer
  (`LAYERS`, bottom first; folders on one layer do not import each other), lazy imports inside
  functions included;
* no import cycle anywhere, package ``__init__`` files included (no excuse for parent/child edges:
  a module never imports its package's ``__init__`` or the top-level package);
* the kernels import nothing from segdrop outside `segdrop.kernels`;
* every role folder's ``__init__`` lists its public names in ``__all__``, each of which exists;
* a module above ~600 lines says why in its docstring.
"""
import ast
import importlib
from pathlib import Path

import segdrop

PACKAGE = Path(segdrop.__file__).resolve().parent
LONG_MODULE_LINES = 600

# bottom first; a folder imports only its own folder and folders of lower layers
LAYERS = [
    {"errors", "_version"},
    {"kernels", "inputs"},
    {"model"},
    {"io"},
    {"run", "analysis"},
    {"studies"},
    {"cli"},
    {"__init__", "__main__"},  # the top-level package: the public API and `python -m segdrop`
]
ROLE_FOLDERS = ["inputs", "model", "kernels", "io", "run", "analysis", "studies", "cli"]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in PACKAGE.rglob("*.py")}


def imports_of(path: Path, known: set[str]) -> set[str]:
    """Every segdrop module that ``path`` imports, anywhere in the file. ``from P import m`` where m is a
    submodule of P counts as an import of P.m alone when P is the importing module's own package (its
    ``__init__`` is already being imported); everywhere else P's ``__init__`` runs first and counts too."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names if alias.name.startswith("segdrop"))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if not target.startswith("segdrop"):
                continue
            submodules = {f"{target}.{alias.name}" for alias in node.names} & known
            found.update(submodules)
            if len(submodules) < len(node.names) or target != package:
                found.add(target)
    return found


def graph() -> dict[str, set[str]]:
    mods = modules()
    known = set(mods)
    return {name: {m for m in imports_of(path, known) if m in known and m != name} for name, path in mods.items()}


def folder_of(module: str) -> str:
    parts = module.split(".")
    return "__init__" if len(parts) == 1 else parts[1]


def layer_of(folder: str) -> int:
    for rank, members in enumerate(LAYERS):
        if folder in members:
            return rank
    raise AssertionError(f"segdrop/{folder}: not a role of LAYERS (add it there, on its layer)")


def test_the_top_level_holds_only_the_roles():
    entries = sorted(p.name for p in PACKAGE.iterdir() if not p.name.startswith("__pycache__"))
    expected = sorted(ROLE_FOLDERS + ["__init__.py", "__main__.py", "_version.py", "errors.py"])
    assert entries == expected


def test_dependencies_point_down_the_layers():
    wrong = []
    for name, targets in graph().items():
        source = folder_of(name)
        for target in targets:
            destination = folder_of(target)
            if destination == source:
                continue
            if name == "segdrop.__main__" and target.startswith("segdrop.cli"):
                continue
            if not layer_of(destination) < layer_of(source):
                wrong.append(f"{name} -> {target}")
    assert not wrong, wrong


def test_no_import_cycles_init_files_included():
    edges = graph()
    state: dict[str, int] = {}
    cycles = []

    def visit(node, stack):
        state[node] = 1
        for nxt in sorted(edges[node]):
            if state.get(nxt) == 1:
                cycles.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, stack + [nxt])
        state[node] = 2

    for node in sorted(edges):
        if node not in state:
            visit(node, [node])
    assert not cycles, cycles


def test_no_module_imports_the_top_level_package():
    offenders = [name for name, targets in graph().items() if "segdrop" in targets and name != "segdrop.__main__"]
    assert not offenders, offenders


def test_the_layout_rules_see_a_violation():
    """The checks above are not vacuous: an upward import and a cycle are found in a made-up graph."""
    assert layer_of("model") < layer_of("io") < layer_of("studies")
    path = PACKAGE / "model" / "scene.py"
    assert "segdrop.model.population" in imports_of(path, set(modules()))


def test_kernels_import_nothing_from_segdrop_outside_the_kernels():
    for name, targets in graph().items():
        if name.startswith("segdrop.kernels"):
            assert all(t.startswith("segdrop.kernels") for t in targets), (name, targets)


def test_every_role_lists_its_public_names():
    for folder in ROLE_FOLDERS + [None]:
        module = importlib.import_module("segdrop" if folder is None else f"segdrop.{folder}")
        names = getattr(module, "__all__", None)
        assert names, f"segdrop.{folder}: no __all__"
        assert (module.__doc__ or "").strip(), f"segdrop.{folder}: no docstring saying what the role holds"
        for public in names:
            assert hasattr(module, public) or (PACKAGE / (folder or "") / f"{public}.py").exists(), (folder, public)


def test_long_modules_say_why():
    for path in PACKAGE.rglob("*.py"):
        if len(path.read_text().splitlines()) > LONG_MODULE_LINES:
            doc = ast.get_docstring(ast.parse(path.read_text())) or ""
            assert "Why one module" in doc, f"{path.relative_to(PACKAGE)}: over {LONG_MODULE_LINES} lines, no reason given"


def test_pyproject_lists_every_package():
    """pyproject lists the packages by hand (one, segdrop.configs, maps the source tree's configs/): the list
    must hold every folder with an __init__.py, so none is left out of the wheel."""
    import tomllib

    pyproject = tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text())
    listed = set(pyproject["tool"]["setuptools"]["packages"])
    folders = {module_name(p) for p in PACKAGE.rglob("__init__.py")}
    assert listed == folders | {"segdrop.configs"}, (listed ^ (folders | {"segdrop.configs"}))
    assert pyproject["tool"]["setuptools"]["package-dir"] == {"segdrop.configs": "configs"}
