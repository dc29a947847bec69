"""The packages import one way, as docs/architecture.md draws them, and no module imports itself
back through any chain of imports, counting the imports inside functions (a lazy import hides a
cycle from Python, not from this test). Read statically from the source with ast, so the test
sees every import, taken or not.

The declared graph: each unit, and the units it may import.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = {                       # import name -> where its source is
    "bipedq_core": ROOT / "protocol" / "bipedq_core",
    "sim2d": ROOT / "sim2d",
    "sim3d": ROOT / "sim3d",
    "cm530emu": ROOT / "cm530emu",
    "bipedq": ROOT / "host" / "bipedq",
    "bipedq_rigs": ROOT / "host" / "bipedq_rigs",
}
# Units: a package, or a part of bipedq by role. A module belongs to the unit of its longest
# prefix here.
UNITS = {
    "bipedq_core": "the task: profile, messages, table layout, chain, reward, spaces, framing",
    "sim2d": "the pymunk robot, its envs and the virtual robot",
    "sim3d": "the MuJoCo robot, on sim2d's env contract",
    "cm530emu": "the CM-530 board emulated",
    "bipedq": "the product: link, robot, learners, training, evaluation, HIL",
    "bipedq_rigs": "the test rigs: faults, power cuts",
    "bipedq.experiments": "report, sweeps, benchmarks, the sim2d-sim3d study",
    "bipedq.cli": "the command line",
    "bipedq.commands": "the command line",
}
ALLOWED = {
    "bipedq_core": set(),
    "sim2d": {"bipedq_core"},
    "sim3d": {"bipedq_core", "sim2d"},
    "cm530emu": {"bipedq_core", "sim2d"},
    "bipedq": {"bipedq_core", "sim2d", "sim3d", "cm530emu"},
    "bipedq_rigs": {"bipedq", "bipedq_core", "sim2d", "sim3d", "cm530emu"},
    "bipedq.experiments": {"bipedq", "bipedq_rigs", "bipedq_core", "sim2d", "sim3d", "cm530emu",
                           # a sweep's runs are `bipedq train` command lines, parsed by its parser
                           "bipedq.cli", "bipedq.commands"},
    "bipedq.cli": {"bipedq.commands", "bipedq"},
    "bipedq.commands": {"bipedq", "bipedq.experiments", "bipedq_core", "sim2d", "sim3d", "cm530emu"},
}


def modules() -> dict[str, Path]:
    found = {}
    for package, folder in PACKAGES.items():
        for path in sorted(folder.rglob("*.py")):
            parts = path.relative_to(folder).with_suffix("").parts
            if "tests" in parts:
                continue
            name = ".".join((package, *parts))
            found[name.removesuffix(".__init__")] = path
    return found


def imported(name: str, path: Path, known: dict) -> set[str]:
    """The modules of ours `name` imports anywhere in its source. `from P import M` imports the
    module P.M where there is one, and P (its __init__) only for names that are not modules."""
    def ours(target: str) -> str | None:
        while target and target not in known:
            target = target.rpartition(".")[0]
        return target or None

    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package[:len(package) - node.level + 1] + ([base] if base else []))
            subs = [f"{base}.{a.name}" for a in node.names]
            targets = [s if s in known else base for s in subs]
        else:
            continue
        out |= {t for t in map(ours, targets) if t and t != name}
    return out


def unit_of(module: str) -> str:
    return max((u for u in UNITS if module == u or module.startswith(u + ".")), key=len)


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    known = modules()
    return {name: imported(name, path, known) for name, path in known.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every strongly connected set of more than one module (Tarjan), each sorted."""
    index, low, stack, on, found, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            scc = []
            while True:
                w = stack.pop()
                on.discard(w)
                scc.append(w)
                if w == v:
                    break
            if len(scc) > 1:
                found.append(sorted(scc))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_every_package_is_read(graph):
    for package in PACKAGES:
        assert any(m == package or m.startswith(package + ".") for m in graph), package
    assert {"bipedq.link.client", "bipedq.training.loop", "sim2d.env", "cm530emu.board"} <= set(graph)


def test_no_module_imports_itself_back_even_through_a_lazy_import(graph):
    assert cycles(graph) == []


def test_each_unit_imports_only_what_the_declared_graph_allows(graph):
    bad = sorted(f"{a} -> {b}" for a, targets in graph.items() for b in targets
                 if unit_of(b) != unit_of(a) and unit_of(b) not in ALLOWED[unit_of(a)])
    assert bad == []


def test_the_checks_catch_a_lazy_cycle_and_a_wrong_way_import(tmp_path):
    # the test's own machinery, on a made-up pair of modules
    (tmp_path / "a.py").write_text("def f():\n    from sim2d import b\n")
    (tmp_path / "b.py").write_text("import sim2d.a\n")
    known = {"sim2d.a": tmp_path / "a.py", "sim2d.b": tmp_path / "b.py", "sim2d": tmp_path / "x.py"}
    g = {n: imported(n, p, known) for n, p in known.items() if p.exists()}
    assert cycles(g) == [["sim2d.a", "sim2d.b"]]
    assert unit_of("bipedq.experiments.report.runs") == "bipedq.experiments"
    assert "bipedq" not in ALLOWED["sim2d"]
