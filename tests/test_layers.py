"""The package's layout is its architecture: subpackages in layers, each importing only from its own layer and those
below (every import read with ``ast``, those inside functions included), no circle between modules, and no file of
the methods package over 400 lines."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "xdimlib"
LAYERS = ["sim", "core", "learn", "imitation", "pipeline", "reports", ""]
"""Lowest first; "" is the top level (the command line, the benchmarks, the plan)."""


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def layer(module: str) -> int:
    parts = module.split(".")
    sub = parts[1] if len(parts) > 2 or (len(parts) == 2 and parts[1] in LAYERS) else ""
    return LAYERS.index(sub)


def imports(module: str) -> set[str]:
    """The package's modules ``module`` imports anywhere in its file (a name imported from a package counts as its
    submodule where one exists)."""
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "xdimlib"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            elif (node.module or "").split(".")[0] == "xdimlib":
                target = node.module
            else:
                continue
            subs = {f"{target}.{a.name}" for a in node.names} & set(MODULES)
            found |= subs or {target}
    return {m for m in found if m in MODULES and m != module}


def test_every_module_sits_in_a_layer():
    assert {m.split(".")[1] for m in MODULES if m.count(".") >= 2} <= set(LAYERS)
    assert {m for m in MODULES if m.count(".") == 1 and m.split(".")[1] not in LAYERS} == {
        "xdimlib.__main__", "xdimlib.bench", "xdimlib.cli", "xdimlib.plan"}


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_imports_from_a_higher_layer(module):
    higher = sorted(m for m in imports(module) if layer(m) > layer(module))
    assert not higher, f"{module} (layer {LAYERS[layer(module)] or 'top'}) imports {higher}"


def test_no_circle_between_modules():
    graph = {m: imports(m) for m in MODULES}
    done, path = set(), []

    def visit(m: str) -> None:
        if m in path:
            pytest.fail(f"an import circle: {' → '.join(path[path.index(m):] + [m])}")
        if m in done:
            return
        path.append(m)
        for n in sorted(graph[m]):
            if n != "xdimlib":  # importing any submodule runs the package's __init__ first: not a circle
                visit(n)
        path.pop()
        done.add(m)

    for m in sorted(graph):
        visit(m)


def test_the_methods_are_a_package_of_small_files():
    files = sorted((PACKAGE / "imitation" / "methods").glob("*.py"))
    assert {f.stem for f in files} >= {"__init__", "base", "extractors", "gate", "heads", "aligners"}
    assert max(len(f.read_text().splitlines()) for f in files) < 400
