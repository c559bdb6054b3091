"""The layout's rules, read off the source (AST): no import loop between spg's modules, a
private name used only inside its own package, numba kernels with at most 12 arguments, and
verification/ and tests/ on the public API of spg only.

Each rule fails with the offending file, line and name, so a change that breaks one says where.
"""
from __future__ import annotations

import ast
import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SPG = os.path.join(ROOT, "spg")
MAX_KERNEL_ARGS = 12


def _modules():
    """{dotted module name: (path, package)} of every module under spg/."""
    out = {}
    for dp, _, files in os.walk(SPG):
        for f in files:
            if f.endswith(".py"):
                path = os.path.join(dp, f)
                mod = os.path.relpath(path[:-3], ROOT).replace(os.sep, ".")
                if mod.endswith(".__init__"):
                    mod = mod[: -len(".__init__")]
                    pkg = mod
                else:
                    pkg = mod.rsplit(".", 1)[0]
                out[mod] = (path, pkg)
    return out


MODULES = _modules()


def _resolve(pkg: str, node: ast.ImportFrom) -> str:
    base = pkg.split(".")
    if node.level > 1:
        base = base[: len(base) - (node.level - 1)]
    return ".".join(base) + (("." + node.module) if node.module else "")


def _module_of(name: str) -> str:
    while name not in MODULES and "." in name:
        name = name.rsplit(".", 1)[0]
    return name


def _imports(mod: str):
    """(line, imported module, imported names) of every import of ``mod`` inside spg."""
    path, pkg = MODULES[mod]
    tree = ast.parse(open(path).read())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            target = _resolve(pkg, node) if node.level else (node.module or "")
            if not target.startswith("spg"):
                continue
            for a in node.names:
                sub = f"{target}.{a.name}"
                if sub in MODULES:
                    yield node.lineno, sub, ()
                else:
                    yield node.lineno, _module_of(target), (a.name,)
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("spg"):
                    yield node.lineno, _module_of(a.name), ()


def _graph():
    return {m: {t for _, t, _ in _imports(m)} - {m} for m in MODULES}


def _cycles(graph):
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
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

    for v in graph:
        if v not in index:
            visit(v)
    return out


def _package(mod: str) -> str:
    """The layer package of a module: spg.<layer> (spg itself for spg/__init__)."""
    parts = mod.split(".")
    return ".".join(parts[:2])


def test_no_import_loop():
    assert _cycles(_graph()) == []


def test_private_names_stay_in_their_package():
    bad = []
    for mod in MODULES:
        for line, target, names in _imports(mod):
            if _package(target) == _package(mod):
                continue
            leaf = target.rsplit(".", 1)[-1]
            for n in (leaf,) + tuple(names):
                if n.startswith("_") and not n.startswith("__"):
                    bad.append(f"{MODULES[mod][0]}:{line} imports {target}.{n}" if n != leaf else
                               f"{MODULES[mod][0]}:{line} imports the private module {target}")
    assert bad == []


def test_private_attributes_of_other_packages_modules_are_not_used():
    # ``alias._x`` where ``alias`` is a module imported from another layer package
    bad = []
    for mod, (path, pkg) in MODULES.items():
        tree = ast.parse(open(path).read())
        aliases = {}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level:
                target = _resolve(pkg, node)
                for a in node.names:
                    if f"{target}.{a.name}" in MODULES:
                        aliases[a.asname or a.name] = f"{target}.{a.name}"
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")
                    and isinstance(node.value, ast.Name) and node.value.id in aliases
                    and _package(aliases[node.value.id]) != _package(mod)):
                bad.append(f"{path}:{node.lineno} {aliases[node.value.id]}.{node.attr}")
    assert bad == []


def _decorator_names(fn):
    for d in fn.decorator_list:
        node = d.func if isinstance(d, ast.Call) else d
        if isinstance(node, ast.Attribute):
            yield node.attr
        elif isinstance(node, ast.Name):
            yield node.id


def test_numba_kernels_take_at_most_12_arguments():
    bad = []
    for mod, (path, _) in MODULES.items():
        for node in ast.walk(ast.parse(open(path).read())):
            if isinstance(node, ast.FunctionDef) and {"njit", "jit"} & set(_decorator_names(node)):
                a = node.args
                n = len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs) + bool(a.vararg) + bool(a.kwarg)
                if n > MAX_KERNEL_ARGS:
                    bad.append(f"{path}:{node.lineno} {node.name} takes {n} arguments")
    assert bad == []


def _private_uses(path):
    """Private names a file outside spg reaches: imports of ``_x`` from spg modules (or of a
    private spg module) and every attribute ``obj._x`` on anything but ``self`` / ``cls`` (a
    test or a study that needs an internal gets a public, documented hook instead)."""
    tree = ast.parse(open(path).read())
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "spg":
            if any(p.startswith("_") for p in node.module.split(".")):
                out.append((node.lineno, node.module))
            out += [(node.lineno, f"{node.module}.{a.name}") for a in node.names
                    if a.name.startswith("_") and not a.name.startswith("__")]
        elif isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            if not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")):
                out.append((node.lineno, ast.unparse(node)))
    return out


@pytest.mark.parametrize("folder", ["tests", "verification"])
def test_tests_and_studies_use_the_public_api(folder):
    bad = []
    for dp, _, files in os.walk(os.path.join(ROOT, folder)):
        for f in files:
            if f.endswith(".py"):
                path = os.path.join(dp, f)
                bad += [f"{os.path.relpath(path, ROOT)}:{line} {name}" for line, name in _private_uses(path)]
    assert bad == []
