"""The layering of ``senmp``: no part imports one above it, not even lazily.

Every import in ``src/senmp`` counts: module level and inside functions, ``import x``,
``from x import y``, relative imports, ``if TYPE_CHECKING:`` imports, the string literal given to
``importlib.import_module``/``__import__``, and the ``"senmp.x.y:obj"`` strings (and exact
``"senmp.x.y"`` module names) that the code resolves later. Not counted: the names the package's
``__init__`` defines itself (``from senmp import __version__``: it runs before any module of
the package anyway) and imports under ``if __name__ == "__main__":`` (a module run as a script).
Target layering (issue 19), bottom first:

    foundation (errors, the registry, small helpers) → config → model → {search, tasks} → run
    → {analysis, viz, bench} → cli

A part imports only parts of lower layers, and the parts of one layer in braces do not import
each other. ``KNOWN_VIOLATIONS`` is a ratchet: the exact edges that break this today, each with
the issue-19 item that removes it. An edge not in it fails the test, and so does an entry that no
longer exists (remove it: the set only shrinks).
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "senmp"

Layers = tuple[tuple[str, tuple[str, ...], bool], ...]  # (name, parts, independent), bottom first

# The layers, bottom first: each a tuple of parts (a subpackage or a top-level module).
# `independent` layers are braces in the target: their parts do not import each other.
# Parts of one layer that is not independent may import each other.
LAYERS: Layers = (
    # errors and the registry at the bottom, with the helpers that need nothing else of senmp
    ("foundation", ("senmp.errors", "senmp.registry", "senmp._registry", "senmp._atomic",
                    "senmp._paths", "senmp._procs", "senmp._numba_cache", "senmp.interrupts",
                    "senmp._optional", "senmp.policy"),
     False),
    ("config", ("senmp.config",), False),
    ("model", ("senmp.model",), False),
    ("search, tasks", ("senmp.search", "senmp.tasks"), True),
    # the run, with the two command-line helpers that read only the configuration: the
    # progress display (a run hook) and the options made from attribute tables
    ("run", ("senmp.run", "senmp.progress", "senmp.arguments"), False),
    ("analysis, viz, bench", ("senmp.analysis", "senmp.viz", "senmp.bench"), True),
    # the command and the library's front: `senmp` (the package's __init__) and `senmp.api`;
    # `senmp.commands` joins what the independent layer below keeps apart (the registered
    # analyses with their figures: `senmp analysis`, the report of an analysis directory)
    ("cli", ("senmp.cli", "senmp.__main__", "senmp.api", "senmp", "senmp.commands"), False),
)

# Edges the layers allow that the target still rules out: (importer prefix, imported prefix).
FORBIDDEN = {
    ("senmp.run", "senmp.search.senmp"): "the loop knows searches by their protocol only",
    ("senmp.run", "senmp.search.cmaes"): "the loop knows searches by their protocol only",
}

# Strings that look like module names but name no import.
NOT_IMPORTS = {
    "senmp.tasks": "the entry-point group of third-party systems",
    "senmp.cli": "compared with the argument of `python -m` (interrupts.is_command)",
}

# (importer, imported) edges against the layering today, each removed by the restructuring
# of issue 19 section 1 (the item named in the comment). Remove an entry when its edge is gone.
KNOWN_VIOLATIONS: dict[tuple[str, str], str] = {
}


# -- the parser --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Edge:
    importer: str
    imported: str
    line: int
    kind: str  # "import", "type-checking import", "import_module", "string"

    def __str__(self) -> str:
        return f"{self.importer} → {self.imported} (line {self.line}, {self.kind})"


DOTTED = re.compile(r"[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)+(?::[A-Za-z_][\w.]*)?")


def modules_of(root: Path) -> dict[str, Path]:
    """Every module of the package in ``root`` by dotted name (a package by its __init__)."""
    found = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        found[".".join(parts)] = path
    return found


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The module ``name`` names, or the longest known module it is inside of."""
    parts = name.split(".")
    for end in range(len(parts), 0, -1):
        if ".".join(parts[:end]) in modules:
            return ".".join(parts[:end])
    return None


def _lines_under(nodes: list[ast.AST], test: str) -> set[int]:
    """The lines of the bodies of the ``if`` statements whose test reads ``test``."""
    lines: set[int] = set()
    for node in nodes:
        if isinstance(node, ast.If) and ast.unparse(node.test) in (test, f"typing.{test}"):
            for inner in node.body:
                lines.update(range(inner.lineno, (inner.end_lineno or inner.lineno) + 1))
    return lines


def _is_import_call(node: ast.Call) -> bool:
    func = node.func
    name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
    return name in ("import_module", "__import__")


def _is_registry(node: ast.Call) -> bool:
    """``Registry(...)`` (or ``registry.Registry(...)``): a registry and its built-ins."""
    f = node.func
    return (isinstance(f, ast.Name) and f.id == "Registry") or \
        (isinstance(f, ast.Attribute) and f.attr == "Registry")


def edges_of(root: Path, not_imports: dict[str, str] | None = None) -> list[Edge]:
    """Every import between modules of the package in ``root``, each once per line."""
    not_imports = not_imports or {}
    package = root.name
    modules = modules_of(root)
    own = root_names(root)
    found: set[Edge] = set()
    for module, path in modules.items():
        nodes = list(ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))))
        typing_only = _lines_under(nodes, "TYPE_CHECKING")
        # a module run as a script is the program's top: what it imports then is no dependency
        # of the module (`python -m senmp.bench.cli` calls senmp.cli)
        script = _lines_under(nodes, "__name__ == '__main__'")
        here = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
        calls = {id(n.args[0]) for n in nodes if isinstance(n, ast.Call)
                 and _is_import_call(n) and n.args and isinstance(n.args[0], ast.Constant)}
        # the built-ins of a `Registry(...)` are "module:object" strings looked up lazily, the
        # first time a file names them, like an entry point: a registration, not an import
        registered = {id(c) for n in nodes if isinstance(n, ast.Call) and _is_registry(n)
                      for c in ast.walk(n) if isinstance(c, ast.Constant)}
        for node in nodes:
            targets: list[str] = []
            kind = "import"
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = here[: len(here) - node.level + 1]
                    origin = ".".join(base + ([node.module] if node.module else []))
                else:
                    origin = node.module or ""
                for alias in node.names:
                    sub = f"{origin}.{alias.name}"
                    if origin == package and alias.name in own:
                        continue  # the package's own __version__ and the like
                    targets.append(sub if sub in modules else origin)
            elif isinstance(node, ast.Constant) and isinstance(node.value, str):
                text = node.value
                if id(node) in calls:
                    targets, kind = [text], "import_module"
                elif DOTTED.fullmatch(text) and text not in not_imports \
                        and id(node) not in registered:
                    name = text.split(":")[0]
                    if ":" in text or name in modules:  # "module:object", or a module's name
                        targets, kind = [name], "string"
            if not targets or getattr(node, "lineno", 0) in script:
                continue
            if kind == "import" and node.lineno in typing_only:
                kind = "type-checking import"
            for target in targets:
                if target != package and not target.startswith(package + "."):
                    continue
                imported = _resolve(target, modules)
                if imported is not None and imported != module:
                    found.add(Edge(module, imported, node.lineno, kind))
    return sorted(found, key=lambda e: (e.importer, e.imported, e.line))


def root_names(root: Path) -> set[str]:
    """Names the package's __init__ defines itself (``__version__``): importing them from the
    package adds no dependency, since the package's __init__ runs before any of its modules."""
    tree = ast.parse((root / "__init__.py").read_text(encoding="utf-8"))
    names = set()
    for node in tree.body:
        if isinstance(node, ast.Assign | ast.AnnAssign):
            for target in node.targets if isinstance(node, ast.Assign) else [node.target]:
                if isinstance(target, ast.Name):
                    names.add(target.id)
    return names


# -- the layering ------------------------------------------------------------------------------

def part_of(module: str, layers: Layers) -> str | None:
    """The longest listed part that ``module`` is or is inside of (the package itself, a part
    without a dot, holds only its __init__)."""
    parts = {p for _, members, _ in layers for p in members}
    name = module.split(".")
    for end in range(len(name), 1, -1):
        if ".".join(name[:end]) in parts:
            return ".".join(name[:end])
    return module if module in parts else None


def _inside(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


def violations(edges: list[Edge], layers: Layers, forbidden: dict[tuple[str, str], str]
               ) -> list[Edge]:
    """The edges against ``layers``, and those ``forbidden`` names by (importer, imported)
    prefixes although the layers allow them."""
    rank = {p: (i, independent) for i, (_, members, independent) in enumerate(layers)
            for p in members}
    bad = []
    for edge in edges:
        a, b = part_of(edge.importer, layers), part_of(edge.imported, layers)
        if any(_inside(edge.importer, x) and _inside(edge.imported, y) for x, y in forbidden):
            bad.append(edge)
        elif a is not None and b is not None and a != b:
            (ra, independent), (rb, _) = rank[a], rank[b]
            if rb > ra or (rb == ra and independent):
                bad.append(edge)
    return bad


def part_cycles(edges: list[Edge], layers: Layers) -> list[list[str]]:
    """The strongly connected groups of more than one part in the graph between parts."""
    graph: dict[str, set[str]] = {}
    for edge in edges:
        a, b = part_of(edge.importer, layers), part_of(edge.imported, layers)
        if a is not None and b is not None and a != b:
            graph.setdefault(a, set()).add(b)
            graph.setdefault(b, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    groups: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's algorithm
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(groups)


@dataclass
class Report:
    new: list[Edge]               # violations not in the known set
    gone: list[tuple[str, str]]   # known violations that no longer exist
    unplaced: list[str]           # modules in no layer
    cycles: list[list[str]]       # strongly connected parts (the whole graph, known included)


def layering_report(root: Path, layers: Layers, known: dict[tuple[str, str], str],
                    not_imports: dict[str, str],
                    forbidden: dict[tuple[str, str], str] | None = None) -> Report:
    edges = edges_of(root, not_imports)
    bad = violations(edges, layers, forbidden or {})
    present = {(e.importer, e.imported) for e in bad}
    return Report(
        new=[e for e in bad if (e.importer, e.imported) not in known],
        gone=sorted(k for k in known if k not in present),
        unplaced=sorted(m for m in modules_of(root) if part_of(m, layers) is None),
        cycles=part_cycles(edges, layers),
    )


# -- the package -------------------------------------------------------------------------------
def test_senmp_keeps_to_its_layering_apart_from_the_known_violations() -> None:
    report = layering_report(SRC, LAYERS, KNOWN_VIOLATIONS, NOT_IMPORTS, FORBIDDEN)
    lines = []
    if report.unplaced:
        lines.append("modules in no layer (add their part to LAYERS in tests/test_layering.py):")
        lines += [f"  {m}" for m in report.unplaced]
    if report.new:
        lines.append("imports against the layering "
                     + " → ".join(f"{{{name}}}" if independent else name
                                  for name, _, independent in LAYERS)
                     + " (bottom first), or FORBIDDEN:")
        lines += [f"  {e}" for e in report.new]
    if report.gone:
        lines.append("known violations that no longer exist (remove them from "
                     "KNOWN_VIOLATIONS):")
        lines += [f"  {a} → {b}" for a, b in report.gone]
    if lines and report.cycles:
        lines.append("cycles between parts: "
                     + "; ".join(" ↔ ".join(c) for c in report.cycles))
    assert not lines, "\n" + "\n".join(lines)


def test_every_part_is_in_one_layer_and_every_known_violation_says_what_removes_it() -> None:
    parts = [p for _, members, _ in LAYERS for p in members]
    assert len(parts) == len(set(parts))
    for (importer, imported), why in KNOWN_VIOLATIONS.items():
        assert importer.startswith("senmp.") and imported.startswith("senmp."), importer
        assert why.strip(), f"{importer} → {imported}: say which item of issue 19 removes it"


# -- the parser and the checks, on a package made for them -------------------------------------
def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    root = tmp_path / "pkg"
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    return root


TOY_LAYERS: Layers = (
    ("low", ("pkg.low",), False),
    ("middle", ("pkg.left", "pkg.right"), True),
    ("high", ("pkg.high", "pkg"), False),
)


@pytest.fixture
def toy(tmp_path: Path) -> Path:
    return _package(tmp_path, {
        "__init__.py": "__version__ = '1'\nfrom pkg.high import api\n",
        "low/__init__.py": "",
        "low/base.py": (
            "from pkg import __version__\n"          # a name the package defines: no edge
            "def later():\n"
            "    from pkg.high.api import thing\n"    # function-level, upward
            "    return thing\n"
            "TASK = 'pkg.right.task:Task'\n"         # a module:object string resolved later
            "GROUP = 'pkg.left'\n"                   # a name, not an import (listed as such)
            "PLUGINS = Registry('x', {'a': 'pkg.high.api:thing'})\n"  # a registry's built-in
        ),
        "low/util.py": "from . import base\nfrom .base import later\n",  # relative, one part
        "left/__init__.py": "import importlib\n"
                            "def load():\n    return importlib.import_module('pkg.right')\n",
        "left/mod.py": "from typing import TYPE_CHECKING\n"
                       "if TYPE_CHECKING:\n    from ..right import task\n"  # relative, typing
                       "from ..low import base\n",
        "right/__init__.py": "",
        "right/task.py": "import pkg.low.util\nclass Task: ...\n",
        "high/__init__.py": "",
        "high/api.py": "import pkg.left.mod\nthing = 1\n",
        "right/script.py": "if __name__ == '__main__':\n    import pkg.high.api\n",  # no edge
    })


def test_the_parser_sees_function_level_relative_typing_and_string_imports(toy: Path) -> None:
    edges = {(e.importer, e.imported, e.kind)
             for e in edges_of(toy, {"pkg.left": "a name, not an import"})}
    assert edges == {
        ("pkg", "pkg.high.api", "import"),
        ("pkg.low.base", "pkg.high.api", "import"),
        ("pkg.low.base", "pkg.right.task", "string"),
        ("pkg.low.util", "pkg.low.base", "import"),
        ("pkg.left", "pkg.right", "import_module"),
        ("pkg.left.mod", "pkg.right.task", "type-checking import"),
        ("pkg.left.mod", "pkg.low.base", "import"),
        ("pkg.right.task", "pkg.low.util", "import"),
        ("pkg.high.api", "pkg.left.mod", "import"),
    }


def test_upward_and_sibling_imports_are_violations_and_cycles_are_found(toy: Path) -> None:
    known = {("pkg.low.base", "pkg.high.api"): "known", ("pkg.low.x", "pkg.y"): "gone"}
    report = layering_report(toy, TOY_LAYERS, known, {"pkg.left": "a name"})
    assert [str(e).split(" (")[0] for e in report.new] == [
        "pkg.left → pkg.right",            # parts of an independent layer
        "pkg.left.mod → pkg.right.task",   # the same, for typing only
        "pkg.low.base → pkg.right.task",   # upward, through a string
    ]
    assert report.gone == [("pkg.low.x", "pkg.y")]
    assert report.unplaced == []
    assert report.cycles == [["pkg.high", "pkg.left", "pkg.low", "pkg.right"]]


def test_a_forbidden_edge_is_a_violation_although_the_layers_allow_it(toy: Path) -> None:
    forbidden = {("pkg.high", "pkg.left.mod"): "high knows left by its protocol only"}
    report = layering_report(toy, TOY_LAYERS, {("pkg.low.base", "pkg.high.api"): "known"},
                             {"pkg.left": "a name"}, forbidden)
    assert "pkg.high.api → pkg.left.mod" in [str(e).split(" (")[0] for e in report.new]


def test_a_module_in_no_layer_is_reported(toy: Path) -> None:
    (toy / "stray.py").write_text("", encoding="utf-8")
    assert layering_report(toy, TOY_LAYERS, {}, {}).unplaced == ["pkg.stray"]


def test_a_package_that_keeps_to_its_layers_passes(tmp_path: Path) -> None:
    root = _package(tmp_path, {"__init__.py": "", "low/__init__.py": "", "low/x.py": "",
                               "left/__init__.py": "from pkg.low import x\n",
                               "right/__init__.py": "def f():\n    import pkg.low.x\n",
                               "high/__init__.py": "import pkg.left\nimport pkg.right\n"})
    report = layering_report(root, TOY_LAYERS, {}, {})
    assert (report.new, report.gone, report.unplaced, report.cycles) == ([], [], [], [])
