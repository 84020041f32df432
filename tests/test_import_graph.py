"""The Python packages import one another in one direction only (a tree, no cycle):
edarm_config (schema, exit codes) and edarm_protocol (the wire codec) are the leaves the
other packages use; nothing imports back into a package
that imports it. Checked from the source with an AST scan (every `import` and `from ...
import`, at module level or inside a function: a lazy import is still a dependency)."""

from __future__ import annotations

import ast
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
