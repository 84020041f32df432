"""The Python packages import one another in one direction only (a tree, no cycle):
edarm_config (schema, exit codes) and edarm_protocol (the wire codec) are the leaves the
other packages use; nothing imports back into a package
that imports it. Checked from the source with an AST scan (every `import` and `from ...
import`, at module level or inside a function: a lazy import is still a dependency)."""

from __future__ import annotations

import ast
import functools
import pathlib


REPO = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = {
    "edarm_config": REPO / "config",
    "edarm_protocol": REPO / "protocol",
    "edarm_native_build": REPO / "tools" / "native_build",
    "edarm_codegen": REPO / "tools" / "codegen" / "edarm_codegen",
    "hil_sim": REPO / "hil_sim",
    "edarm": REPO / "host" / "edarm",
}


@functools.lru_cache(maxsize=1)  # one scan of the tree for all the tests below (they only read it)
def import_edges() -> dict:
    """(importer, imported) package pairs -> the files that make them."""
    edges: dict = {}
    for pkg, root in PACKAGES.items():
        for path in sorted(root.rglob("*.py")):
            tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
            for node in ast.walk(tree):
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                else:
                    continue
                for name in names:
                    top = name.split(".")[0]
                    if top in PACKAGES and top != pkg:
                        edges.setdefault((pkg, top), set()).add(str(path.relative_to(REPO)))
    return edges


def cycles(edges) -> list:
    """Every edge that lies on a cycle of the package graph."""
    graph: dict = {p: set() for p in PACKAGES}
    for a, b in edges:
        graph[a].add(b)

    def reaches(src, dst, seen=()):
        return any(n == dst or (n not in seen and reaches(n, dst, seen + (n,))) for n in graph[src])

    return sorted((a, b) for a, b in edges if reaches(b, a))


def test_the_scan_sees_imports():
    """The scan is not vacuous: the known dependencies on the leaf are found."""
    edges = import_edges()
    assert ("edarm", "edarm_config") in edges and ("edarm_codegen", "edarm_config") in edges


def test_edarm_config_is_a_leaf():
    edges = import_edges()
    out = {b: files for (a, b), files in edges.items() if a == "edarm_config"}
    assert not out, f"edarm_config must import none of the other packages: {out}"


def test_edarm_protocol_uses_only_edarm_config():
    edges = import_edges()
    out = {b: files for (a, b), files in edges.items() if a == "edarm_protocol" and b != "edarm_config"}
    assert not out, f"edarm_protocol (the wire codec) must import only edarm_config: {out}"
    assert ("hil_sim", "edarm_protocol") in edges and ("edarm", "edarm_protocol") in edges


def test_native_build_is_a_leaf_shared_by_the_emulator_and_the_kinematics():
    edges = import_edges()
    out = {b: files for (a, b), files in edges.items() if a == "edarm_native_build"}
    assert not out, f"edarm_native_build must import none of the other packages: {out}"
    assert ("hil_sim", "edarm_native_build") in edges and ("edarm", "edarm_native_build") in edges


def test_codegen_depends_only_on_the_leaf():
    edges = import_edges()
    out = {b: sorted(files) for (a, b), files in edges.items() if a == "edarm_codegen" and b != "edarm_config"}
    assert not out, f"edarm_codegen imports {out}"


def test_cycle_detector_finds_a_cycle():
    graph_edges = {("edarm", "hil_sim"): {"x"}, ("hil_sim", "edarm"): {"y"}, ("edarm", "edarm_config"): {"z"}}
    assert cycles(graph_edges) == [("edarm", "hil_sim"), ("hil_sim", "edarm")]


def test_no_import_cycle_between_packages():
    edges = import_edges()
    found = cycles(edges)
    detail = {f"{a} -> {b}": sorted(edges[(a, b)]) for a, b in found}
    assert not found, f"import cycle between packages: {detail}"


# ---- edarm.robots: the other manipulators, a separate subpackage -----------------------------
# Only the `edarm kin` command module reaches into it (lazily); the robots are kinematics and
# plots, so they never touch the board side (link, arm, commands, CLI, demo).

ROBOTS = REPO / "host" / "edarm" / "robots"
ROBOTS_USERS = {"host/edarm/commands/kin.py"}
BOARD_SIDE = ("edarm.link", "edarm.arm", "edarm.commands", "edarm.cli", "edarm.demo", "edarm.flash", "edarm.scope")


def _imports(path: pathlib.Path, top: str = "edarm") -> set:
    """Absolute names of the `top` modules a file imports (relative imports resolved; for
    `from a import b` both a and a.b, since b may be a module)."""
    base_dir = REPO / "host" if top == "edarm" else REPO
    package = list(path.relative_to(base_dir).parts[:-1])  # the package a relative import starts from
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == top}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] == top:
                found.add(mod)
                found |= {f"{mod}.{a.name}" for a in node.names}
    return found


def _edarm_imports(path: pathlib.Path) -> set:
    return _imports(path, "edarm")


def test_only_the_kin_command_imports_the_robots():
    users = {
        str(p.relative_to(REPO))
        for p in (REPO / "host" / "edarm").rglob("*.py")
        if ROBOTS not in p.parents and any(m.startswith("edarm.robots") for m in _edarm_imports(p))
    }
    assert users <= ROBOTS_USERS, f"edarm.robots imported outside `edarm kin`: {sorted(users - ROBOTS_USERS)}"
    assert users, "the scan sees the kin command's import of edarm.robots"


def test_robots_do_not_import_the_board_side():
    bad = {
        str(p.relative_to(REPO)): sorted(m for m in _edarm_imports(p) if m.startswith(BOARD_SIDE))
        for p in ROBOTS.rglob("*.py")
    }
    bad = {k: v for k, v in bad.items() if v}
    assert not bad, f"edarm.robots reaches the board side: {bad}"
    assert any("edarm.kinematics" in _edarm_imports(p) for p in ROBOTS.rglob("*.py")), "the scan is not vacuous"


# ---- benchmarks/: scripts for the developers, not in the wheel ------------------------------


def test_no_package_imports_a_benchmark_script():
    """benchmarks/ is not installed: a library module that imported one of its scripts would
    work in a checkout and fail for every user of the wheel."""
    scripts = {p.stem for p in (REPO / "benchmarks").glob("*.py")}
    assert scripts, "benchmarks/ holds the benchmark scripts"
    users = {}
    for root in PACKAGES.values():
        for path in root.rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
                names = (
                    [a.name for a in node.names]
                    if isinstance(node, ast.Import)
                    else [node.module]
                    if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module
                    else []
                )
                hits = [n for n in names if n.split(".")[0] in scripts | {"benchmarks"}]
                if hits:
                    users.setdefault(str(path.relative_to(REPO)), []).extend(hits)
    assert not users, f"library modules import benchmark scripts: {users}"


# The measurements a user runs (docs/development.md#benchmarks) stay in the wheel as the
# engines of their commands: only that command imports each.
COMMAND_ENGINES = {
    "edarm.control_bench": ("edarm", {"host/edarm/commands/demo.py"}),
    "edarm.robots.bench": ("edarm", {"host/edarm/commands/kin.py"}),
    "hil_sim.bench": ("hil_sim", {"hil_sim/cli.py"}),
}


def test_each_user_benchmark_is_imported_only_by_its_command():
    for module, (top, allowed) in COMMAND_ENGINES.items():
        users = {
            str(p.relative_to(REPO))
            for p in PACKAGES[top].rglob("*.py")
            if module in _imports(p, top) and not str(p).endswith(module.replace(".", "/") + ".py")
        }
        assert users == allowed, f"{module} imported by {sorted(users)}, expected only {sorted(allowed)}"
