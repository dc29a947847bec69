"""The link's modules import one way and keep to each other's public names: port.py under
channel.py (Channel: requests, replies, seq) under transfer.py (TableTransfer) and
client.py (RobotLink). Read from the source with `ast`, so an import inside a function or under
TYPE_CHECKING counts as much as one at the top (as sim2d/tests/test_sim2d_imports.py guards the
packages)."""
from __future__ import annotations

import ast
from pathlib import Path

import bipedq.link

PACKAGE = "bipedq.link"
LINK_DIR = Path(bipedq.link.__path__[0])

# Each module may import only modules of a lower layer.
LAYERS = {"pacing": 0, "port": 0, "channel": 1, "transfer": 2, "client": 3, "__init__": 4}


def parse_modules(link_dir: Path = LINK_DIR) -> dict[str, ast.Module]:
    """module name ("client", "__init__", ...) -> its syntax tree."""
    return {p.stem: ast.parse(p.read_text(), filename=str(p)) for p in sorted(link_dir.glob("*.py"))}


def _link_imports(node: ast.AST, name: str, modules: set[str]) -> list[str]:
    """The link modules one import statement names (resolving `from bipedq.link import x` and
    relative imports); [] for anything else."""
    if isinstance(node, ast.Import):
        return [a.name.split(".")[2] for a in node.names
                if a.name.startswith(PACKAGE + ".") and a.name.split(".")[2] in modules]
    if not isinstance(node, ast.ImportFrom):
        return []
    if node.level:  # relative: from . import x, from .x import y (in a module of the package itself)
        base = PACKAGE if node.level == 1 else None
        target = f"{base}.{node.module}" if base and node.module else base
    else:
        target = node.module
    if target == PACKAGE:  # from bipedq.link import transfer: a submodule, or a name of __init__
        return [a.name if a.name in modules else "__init__" for a in node.names]
    if target and target.startswith(PACKAGE + "."):
        sub = target.split(".")[2]
        return [sub] if sub in modules else []
    return []


def import_graph(trees: dict[str, ast.Module]) -> dict[str, set[str]]:
    """module -> the link modules it imports, anywhere in its source."""
    modules = set(trees)
    return {name: {m for node in ast.walk(tree) for m in _link_imports(node, name, modules)} - {name}
            for name, tree in trees.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        path.append(m)
        for n in sorted(graph.get(m, ())):
            if state.get(n) == 1:
                return path[path.index(n):] + [n]
            if n not in state and (cycle := visit(n)):
                return cycle
        path.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (cycle := visit(m)):
            return cycle
    return None


def nested_link_imports(trees: dict[str, ast.Module]) -> list[str]:
    """Imports of link modules inside a function or class: the way a cycle hides."""
    modules = set(trees)
    found = []

    def visit(node: ast.AST, name: str, scope: str | None) -> None:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            scope = node.name
        elif isinstance(node, ast.Lambda):
            scope = "lambda"
        if scope is not None:
            found.extend(f"{name}.py:{node.lineno} imports {m} inside {scope}"
                         for m in _link_imports(node, name, modules))
        for child in ast.iter_child_nodes(node):
            visit(child, name, scope)

    for name, tree in trees.items():
        visit(tree, name, None)
    return sorted(found)


def _is_private(attr: str) -> bool:
    return attr.startswith("_") and not (attr.startswith("__") and attr.endswith("__"))


def defined_private_names(tree: ast.Module) -> set[str]:
    """The _names a module's own classes and top level define: methods, class attributes,
    self._x assignments, module-level functions and variables."""
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for t in targets:
                for sub in ast.walk(t):
                    if isinstance(sub, ast.Name):
                        names.add(sub.id)
                    elif isinstance(sub, ast.Attribute) and isinstance(sub.value, ast.Name) and sub.value.id == "self":
                        names.add(sub.attr)
    return {n for n in names if _is_private(n)}


def foreign_private_uses(trees: dict[str, ast.Module]) -> list[str]:
    """obj._name where no class of this module defines _name (so it is another module's private
    attribute), and `from bipedq.link.x import _name`."""
    modules = set(trees)
    found = []
    for name, tree in trees.items():
        own = defined_private_names(tree)
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and _is_private(node.attr) and node.attr not in own:
                found.append((name, node.lineno, ast.unparse(node)))
            elif isinstance(node, ast.ImportFrom) and _link_imports(node, name, modules):
                found += [(name, node.lineno, f"imports {a.name}") for a in node.names if _is_private(a.name)]
    return [f"{name}.py:{line}: {what}" for name, line, what in sorted(found)]


def test_every_link_module_is_parsed_and_layered():
    trees = parse_modules()
    assert {"pacing", "port", "channel", "transfer", "client"} <= set(trees)
    unplaced = sorted(set(trees) - set(LAYERS))
    assert not unplaced, f"new link modules {unplaced}: give them a layer in LAYERS"


def test_the_link_modules_import_one_way():
    graph = import_graph(parse_modules())
    assert find_cycle(graph) is None, f"import cycle in bipedq.link: {' -> '.join(find_cycle(graph))}"
    upward = sorted(f"{m} imports {n}" for m, deps in graph.items() for n in deps if LAYERS[n] >= LAYERS[m])
    assert not upward, f"imports against the layers {LAYERS}: {upward}"
    assert "client" not in graph["transfer"] and {"channel", "transfer"} <= graph["client"]
    assert graph["channel"] & {"transfer", "client"} == set()


def test_no_link_module_imports_another_inside_a_function():
    assert nested_link_imports(parse_modules()) == []


def test_no_link_module_touches_another_modules_private_names():
    trees = parse_modules()
    assert foreign_private_uses(trees) == []
    source = (LINK_DIR / "transfer.py").read_text()
    assert "link._" not in source and "channel._" not in source


def test_the_guard_sees_a_cycle_hidden_in_a_function_and_a_private_call():
    # The shape this guard was written against: client imports transfer inside a method,
    # transfer imports client and calls its private methods.
    trees = {
        "client": ast.parse("class RobotLink:\n"
                            "    def _table_ack(self, msg): ...\n"
                            "    def upload_table(self, t):\n"
                            "        from bipedq.link import transfer\n"
                            "        return transfer.upload_table(self, t)\n"),
        "transfer": ast.parse("from bipedq.link.client import RobotLink\n"
                              "def upload_table(link, t):\n"
                              "    return link._table_ack(t)\n"),
    }
    assert find_cycle(import_graph(trees)) in (["client", "transfer", "client"], ["transfer", "client", "transfer"])
    assert nested_link_imports(trees) == ["client.py:4 imports transfer inside upload_table"]
    assert foreign_private_uses(trees) == ["transfer.py:3: link._table_ack"]
