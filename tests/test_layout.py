"""The package's layout rules (DESIGN: data flows one way): no import cycles among segdrop's modules,
lazy imports inside functions included; the kernels import nothing from segdrop outside
`segdrop.kernels`; a module above ~600 lines says why in its docstring."""
import ast
from pathlib import Path

import segdrop

PACKAGE = Path(segdrop.__file__).resolve().parent
LONG_MODULE_LINES = 600


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports_of(path: Path) -> set[str]:
    """Every segdrop module that ``path`` imports, anywhere in the file."""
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
            if target.startswith("segdrop"):
                found.add(target)
                found.update(f"{target}.{alias.name}" for alias in node.names)
    return found


def graph() -> dict[str, set[str]]:
    modules = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    return {name: {m for m in imports_of(path) if m in modules and m != name} for name, path in modules.items()}


def test_no_import_cycles():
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
    # a package's __init__ re-exporting its submodules is not a cycle of the flow
    cycles = [c for c in cycles if not any(a.startswith(b + ".") or b.startswith(a + ".") for a, b in zip(c, c[1:]))]
    assert not cycles, cycles


def test_kernels_import_nothing_from_segdrop_outside_the_kernels():
    for name, targets in graph().items():
        if name.startswith("segdrop.kernels"):
            assert all(t.startswith("segdrop.kernels") for t in targets), (name, targets)


def test_long_modules_say_why():
    for path in PACKAGE.rglob("*.py"):
        if len(path.read_text().splitlines()) > LONG_MODULE_LINES:
            doc = ast.get_docstring(ast.parse(path.read_text())) or ""
            assert "Why one module" in doc, f"{path.relative_to(PACKAGE)}: over {LONG_MODULE_LINES} lines, no reason given"
