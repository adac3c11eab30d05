"""What the model library imports: numpy, scipy and numba besides the standard library (its
package.xml declares exactly those), and no circle among its own modules."""

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parents[1]
ROOT = PACKAGE_DIR / "cea_arm_model"
SOURCES = sorted(ROOT.rglob("*.py"))
RUNTIME = {"numpy", "scipy", "numba"}
#: Imported inside the one function that needs them, never at run time of the library itself:
#: Pinocchio by the cross-check used by tests and benchmarks, cea_arm_report by the old
#: command names that forward to it.
LAZY = {"pinocchio_model": {"pinocchio"}, "moved_commands": {"cea_arm_report"}}


def _name(path: Path) -> str:
    """The dotted module name of ``path`` inside the package ("control_law" for its __init__)."""
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = frozenset(_name(p) for p in SOURCES)


def _module(name: str) -> str:
    """``name`` or its longest prefix that is a module of the package (an imported function's module)."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name


def _imports(path: Path) -> tuple[set, set]:
    """(modules of this package, other top-level modules) that ``path`` imports anywhere."""
    own, other = set(), set()
    package = _name(path).split(".") if path.stem == "__init__" else _name(path).split(".")[:-1]
    package = [p for p in package if p]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level >= 1:
            base = package[:len(package) - (node.level - 1)] if node.level > 1 else package
            prefix = ".".join([*base, *([node.module] if node.module else [])])
            for alias in node.names:
                target = _module(f"{prefix}.{alias.name}".strip("."))
                if target:
                    own.add(target)
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            other.add(node.module.split(".")[0])
        elif isinstance(node, ast.Import):
            other |= {alias.name.split(".")[0] for alias in node.names}
    return own, other - set(sys.stdlib_module_names) - {"cea_arm_model"}


def test_only_numpy_scipy_numba_at_run_time():
    wrong = {}
    for path in SOURCES:
        _own, other = _imports(path)
        extra = other - RUNTIME - LAZY.get(_name(path), set())
        if extra:
            wrong[path.name] = sorted(extra)
    assert not wrong, f"the model imports more than {sorted(RUNTIME)}: {wrong}"
    for module, names in LAZY.items():  # named here because they are imported, not as a pass
        assert names <= _imports(PACKAGE_DIR / "cea_arm_model" / f"{module}.py")[1], module
    manifest = ET.parse(PACKAGE_DIR / "package.xml").getroot()
    assert {d.text for d in manifest.iter("exec_depend")} == {"python3-numpy", "python3-scipy", "python3-numba"}


def test_no_import_circle_among_the_model_modules():
    graph = {_name(path): _imports(path)[0] - {_name(path)} for path in SOURCES if _name(path)}
    circles = []

    def visit(module, stack):
        for dep in sorted(graph.get(module, ())):
            if dep in stack:
                circles.append(" -> ".join(stack[stack.index(dep):] + [dep]))
            elif dep not in done:
                visit(dep, stack + [dep])
        done.add(module)

    done: set = set()
    for module in sorted(graph):
        if module not in done:
            visit(module, [module])
    assert not circles, f"import circles: {circles}"
