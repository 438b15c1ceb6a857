"""The layers of docs/layers.md hold: imports go down only, nothing imports in a circle, and no
module takes another module's private name.

Every module of the package is parsed with ``ast``: imports at module level and inside
functions, relative imports resolved against the module's package, the parent packages an
import runs (``import hydrolog.io.log`` runs ``hydrolog/io/__init__.py``), and the
``"hydrolog.x.y:attr"`` registries and ``importlib.import_module("hydrolog.x")`` calls that
load modules by name.  The layer order is the numbered list of docs/layers.md, read here.
"""

from __future__ import annotations

import ast
import re
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "hydrolog"
DOC = ROOT / "docs" / "layers.md"
SECTION = "## The layers, bottom to top"
_REGISTRY = re.compile(r"^(hydrolog(?:\.\w+)+):\w+$")

#: known violations still to be removed (kind, description); it only shrinks, and it is empty:
#: a new violation is fixed, not listed (docs/layers.md, "Where a new module goes")
ALLOWED: set[tuple[str, str]] = set()


# ---------------------------------------------------------------- the code's imports


def modules() -> dict[str, tuple[Path, bool]]:
    """Dotted name -> (file, is a package's __init__)."""
    out = {}
    for p in sorted(PKG.rglob("*.py")):
        parts = list(p.relative_to(ROOT).with_suffix("").parts)
        init = parts[-1] == "__init__"
        if init:
            parts = parts[:-1]
        out[".".join(parts)] = (p, init)
    return out


MODULES = modules()


def _ancestors(name: str) -> list[str]:
    parts = name.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


def _base(mod: str, init: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    pkg = mod.split(".") if init else mod.split(".")[:-1]
    pkg = pkg[:len(pkg) - (node.level - 1)]
    return ".".join(pkg + ([node.module] if node.module else []))


class Import:
    """One import of a hydrolog module: ``src`` imports ``dst`` (and, if given, its ``name``)."""

    def __init__(self, src: str, dst: str, line: int, name: str | None = None, how: str = "import"):
        self.src, self.dst, self.line, self.name, self.how = src, dst, line, name, how

    def __repr__(self) -> str:
        what = f"{self.dst}.{self.name}" if self.name else self.dst
        return f"{self.src} -> {what} ({MODULES[self.src][0].relative_to(ROOT)}:{self.line}, {self.how})"


def imports_of(mod: str) -> list[Import]:
    """Every hydrolog import in module ``mod``, wherever in the file it is written."""
    path, init = MODULES[mod]
    tree = ast.parse(path.read_text(), str(path))
    out: list[Import] = []
    bound: dict[str, str] = {}  # local name -> hydrolog module it stands for (for x._y)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "hydrolog":
                    out.append(Import(mod, a.name, node.lineno))
                    if a.asname:
                        bound[a.asname] = a.name
        elif isinstance(node, ast.ImportFrom):
            base = _base(mod, init, node)
            if base.split(".")[0] != "hydrolog":
                continue
            for a in node.names:
                sub = f"{base}.{a.name}"
                if sub in MODULES:  # from hydrolog.io import registry: the module itself
                    out.append(Import(mod, sub, node.lineno))
                    bound[a.asname or a.name] = sub
                else:
                    out.append(Import(mod, base, node.lineno, name=a.name))
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            m = _REGISTRY.match(node.value)
            if m:
                out.append(Import(mod, m.group(1), node.lineno, how="registry"))
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
              and node.func.attr == "import_module" and node.args
              and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)
              and node.args[0].value.startswith("hydrolog")):
            out.append(Import(mod, node.args[0].value, node.lineno, how="import_module"))
    for node in ast.walk(tree):  # module._private through a bound module name
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in bound and _private(node.attr)):
            out.append(Import(mod, bound[node.value.id], node.lineno, name=node.attr, how="attribute"))
    return [i for i in out if i.dst in MODULES]


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


IMPORTS = [i for m in MODULES for i in imports_of(m)]


def module_edges() -> dict[str, set[str]]:
    """src -> modules whose code runs when src's imports run (the parent packages included,
    except src's own parents, which are already importing, and the top ``hydrolog``)."""
    g: dict[str, set[str]] = defaultdict(set)
    for i in IMPORTS:
        own = set(_ancestors(i.src))
        for d in [i.dst] + _ancestors(i.dst):
            if d != i.src and d != "hydrolog" and d not in own and d in MODULES:
                g[i.src].add(d)
    return g


def package_of(mod: str) -> str:
    """``hydrolog.io.log`` -> ``hydrolog.io``; ``hydrolog.rig`` -> itself."""
    return ".".join(mod.split(".")[:2])


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one member (Tarjan), sorted."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(set(graph) | {w for ws in graph.values() for w in ws}):
        if v not in index:
            visit(v)
    return sorted(out)


# ---------------------------------------------------------------- the documented order


def documented_layers(text: str | None = None) -> list[list[str]]:
    """The numbered list under SECTION in docs/layers.md: per item, the backquoted dotted
    names before its dash, e.g. ``3. `hydrolog.io` — ...`` -> ["hydrolog.io"]."""
    text = DOC.read_text() if text is None else text
    assert SECTION in text, f"{DOC}: no '{SECTION}' section"
    body = text.split(SECTION, 1)[1]
    body = re.split(r"^## ", body, maxsplit=1, flags=re.M)[0]
    layers = []
    for line in body.splitlines():
        m = re.match(r"^(\d+)\.\s+(.*)$", line)
        if not m:
            continue
        head = re.split(r"\s[—-]\s", m.group(2), maxsplit=1)[0]
        names = re.findall(r"`([\w.]+)`", head)
        assert names, f"{DOC}: layer item without a module name: {line!r}"
        assert int(m.group(1)) == len(layers) + 1, f"{DOC}: layers numbered out of order at {line!r}"
        layers.append(names)
    assert layers, f"{DOC}: no numbered layer list under '{SECTION}'"
    return layers


LAYERS = documented_layers()


def layer_of(mod: str) -> int | None:
    """Index of the most specific entry naming ``mod`` (the top ``hydrolog`` only by name)."""
    best, depth = None, -1
    for k, names in enumerate(LAYERS):
        for n in names:
            hit = mod == n or (n != "hydrolog" and mod.startswith(n + "."))
            if hit and n.count(".") > depth:
                best, depth = k, n.count(".")
    return best


# ---------------------------------------------------------------- the findings


def findings() -> set[tuple[str, str]]:
    found: set[tuple[str, str]] = set()
    edges = module_edges()
    for comp in cycles(edges):
        found.add(("module cycle", " <-> ".join(comp)))
    pk: dict[str, set[str]] = defaultdict(set)
    for a, bs in edges.items():
        for b in bs:
            if package_of(a) != package_of(b):
                pk[package_of(a)].add(package_of(b))
    for comp in cycles(pk):
        found.add(("package cycle", " <-> ".join(comp)))
    for i in IMPORTS:
        la, lb = layer_of(i.src), layer_of(i.dst)
        if la is not None and lb is not None and lb > la:
            found.add(("upward import", f"{i.src} -> {i.dst}"))
        if i.name and _private(i.name) and i.dst != i.src:
            found.add(("private name", f"{i.src} -> {i.dst}.{i.name}"))
    return found


def _where(kind: str, what: str) -> str:
    """The import lines behind a finding, for the failure message."""
    if kind == "upward import":
        a, b = what.split(" -> ")
        return "; ".join(repr(i) for i in IMPORTS if i.src == a and i.dst == b)
    if kind == "private name":
        a, b = what.split(" -> ")
        return "; ".join(repr(i) for i in IMPORTS if i.src == a and f"{i.dst}.{i.name}" == b)
    members = what.split(" <-> ")
    key = package_of if kind == "package cycle" else (lambda m: m)
    hops: dict[tuple[str, str], Import] = {}
    for i in IMPORTS:
        for d in [i.dst] + _ancestors(i.dst):
            if d == "hydrolog" or d in _ancestors(i.src) or d not in MODULES:
                continue  # as module_edges: the parents being imported, and the top package
            a, b = key(i.src), key(d)
            if a != b and a in members and b in members:
                hops.setdefault((a, b), i)
    # one shortest way round, from the first member back to it
    start, prev, todo = members[0], {}, [members[0]]
    while todo and start not in prev:
        v = todo.pop(0)
        for (a, b) in hops:
            if a == v and b not in prev:
                prev[b] = a
                todo.append(b)
    path, v = [start], start
    while True:
        v = prev[v]
        path.append(v)
        if v == start:
            break
    path.reverse()
    return " then ".join(repr(hops[(a, b)]) for a, b in zip(path, path[1:]))


# ---------------------------------------------------------------- tests


def test_every_module_is_in_a_layer_and_every_entry_names_a_module():
    unplaced = [m for m in MODULES if layer_of(m) is None]
    assert not unplaced, f"modules in no layer of {DOC.relative_to(ROOT)} (place them there): {unplaced}"
    names = [n for layer in LAYERS for n in layer]
    stale = [n for n in names if not any(m == n or m.startswith(n + ".") for m in MODULES)]
    assert not stale, f"{DOC.relative_to(ROOT)} names modules that do not exist: {stale}"
    dup = sorted({n for n in names if names.count(n) > 1})
    assert not dup, f"{DOC.relative_to(ROOT)} places these in two layers: {dup}"


@pytest.mark.parametrize("kind", ["module cycle", "package cycle", "upward import", "private name"])
def test_layers_hold(kind):
    found = {f for f in findings() if f[0] == kind}
    allowed = {f for f in ALLOWED if f[0] == kind}
    new = sorted(found - allowed)
    assert not new, f"{kind}:\n" + "\n".join(f"  {w}\n      at {_where(kind, w)}" for _, w in new)
    gone = sorted(allowed - found)
    assert not gone, f"{kind}: fixed, so take them off ALLOWED in {Path(__file__).name}: {gone}"


# ---------------------------------------------------------------- the checker itself


def test_checker_sees_local_relative_and_registry_imports(tmp_path):
    src = ("import importlib\nfrom . import rls\n"
           "def f():\n    from ..metrics import segments\n    from hydrolog.io.log import _x\n"
           "    return importlib.import_module('hydrolog.sim')\n"
           "K = {'a': 'hydrolog.control.pid:make_pid'}\n")
    tree = ast.parse(src)
    node = [n for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    assert _base("hydrolog.estimation.estimator", False, node[0]) == "hydrolog.estimation"
    assert _base("hydrolog.estimation.estimator", False, node[1]) == "hydrolog.metrics"
    assert _base("hydrolog.estimation", True, node[0]) == "hydrolog.estimation"
    assert _REGISTRY.match("hydrolog.control.pid:make_pid")
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_layer_list_parses_names_and_numbering():
    doc = (f"# x\n{SECTION}\n\ntext\n\n1. `hydrolog.errors` — errors; see `hydrolog.io`\n"
           "2. `hydrolog.io`, `hydrolog.trace` - logs\n\n## Next\n3. `hydrolog.cli` — not read\n")
    assert documented_layers(doc) == [["hydrolog.errors"], ["hydrolog.io", "hydrolog.trace"]]
    with pytest.raises(AssertionError, match="out of order"):
        documented_layers(f"{SECTION}\n1. `a` — x\n3. `b` — y\n")
