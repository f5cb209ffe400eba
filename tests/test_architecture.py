"""The architecture holds: imports go downward only (the import-linter contracts in pyproject.toml,
annotation-only imports included), every module of the product is named in a layer of a contract,
and no module of the tree (coordmotion, benchmarks/, tests/) takes part in an import cycle
(grimp's import graph, lazy imports inside functions and imports for annotations included)."""

from __future__ import annotations

import subprocess
import sys
import tomllib

import grimp
import pytest

from tests.helpers import ROOT

#: The import-linter section of pyproject.toml: its root packages and contracts.
LINTER = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["importlinter"]
#: Everything of ours that imports: the product, its benchmarks and its tests (the last two are
#: folders found from the repository root, not packages of the wheel).
TREE = ("coordmotion", "benchmarks", "tests")


@pytest.fixture(scope="module")
def tree_graph() -> grimp.ImportGraph:
    return grimp.build_graph(*TREE, exclude_type_checking_imports=False)


def test_the_import_contracts_hold():
    # in a fresh process, from the repository root: the packages as this checkout has them
    proc = subprocess.run([sys.executable, "-c", "import sys; from importlinter.cli import lint_imports; "
                           "sys.exit(lint_imports(config_filename='pyproject.toml', no_cache=True, no_logo=True))"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    said = " ".join(proc.stdout.split())  # import-linter wraps a long line
    assert f"Contracts: {len(LINTER['contracts'])} kept, 0 broken." in said
    for contract in LINTER["contracts"]:  # every contract was checked, and kept
        assert f"{contract['name']} KEPT" in said, contract["name"]


def test_no_contract_leaves_out_an_annotation_import():
    # an import for annotations only (if TYPE_CHECKING) is an import of the layers like any other
    assert LINTER.get("exclude_type_checking_imports", False) is False
    assert set(LINTER["root_packages"]) == {"coordmotion", "benchmarks"}


def _layer_names(contract: dict) -> list[str]:
    return [name.strip() for layer in contract["layers"] for name in layer.split("|")]


def unnamed_modules(graph: grimp.ImportGraph, contracts: list[dict]) -> list[str]:
    """The modules a layers contract leaves out: each child of a contract's container (or of the
    package its layers are in) that none of its layers names. A root package named as a layer
    (``coordmotion`` below ``benchmarks``) places the package, not its modules: the contracts of
    coordmotion, coordmotion.planner, ... name those."""
    out = []
    for contract in contracts:
        if contract["type"] != "layers":
            continue
        names = _layer_names(contract)
        if contract.get("containers"):
            packages = {c: {f"{c}.{n}" for n in names} for c in contract["containers"]}
        else:
            packages = {p: set(names) for p in {n.rpartition(".")[0] for n in names} if p}
        for package, named in packages.items():
            if package in graph.modules:
                out += sorted(graph.find_children(package) - named)
    return sorted(set(out))


def test_every_module_of_the_product_is_in_a_layer(tree_graph):
    assert unnamed_modules(tree_graph, LINTER["contracts"]) == []
    assert "coordmotion.cli" in tree_graph.modules and "coordmotion.planner.version" in tree_graph.modules


def test_a_new_module_left_out_of_its_package_contract_is_named():
    graph = grimp.ImportGraph()
    for module in ("coordmotion", "coordmotion.cli", "coordmotion.planner", "coordmotion.planner.report",
                   "coordmotion.planner.report.junit", "coordmotion.planner.report.causes", "coordmotion.planner.nowhere"):
        graph.add_module(module)
    assert unnamed_modules(graph, LINTER["contracts"]) == ["coordmotion.planner.nowhere",
                                                           "coordmotion.planner.report.causes"]


def _cycles(graph: grimp.ImportGraph) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan), each sorted."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(m: str) -> None:
        index[m] = low[m] = len(index)
        stack.append(m)
        on_stack.add(m)
        for d in graph.find_modules_directly_imported_by(m):
            if d not in index:
                visit(d)
                low[m] = min(low[m], low[d])
            elif d in on_stack:
                low[m] = min(low[m], index[d])
        if low[m] == index[m]:
            part = []
            while True:
                n = stack.pop()
                on_stack.discard(n)
                part.append(n)
                if n == m:
                    break
            if len(part) > 1:
                out.append(sorted(part))

    for m in sorted(graph.modules):
        if m not in index:
            visit(m)
    return out


def test_no_import_cycle_anywhere_in_the_tree(tree_graph):
    # the graph was built over the tree's own imports, not over nothing: each part has modules
    # and imports between them (a graph of the old top-level names would have none)
    for root in TREE:
        modules = tree_graph.find_descendants(root)
        assert len(modules) > 5, root
    imports = sum(len(tree_graph.find_modules_directly_imported_by(m)) for m in tree_graph.modules)
    assert imports > 300
    assert tree_graph.direct_import_exists(importer="benchmarks.run", imported="coordmotion.planner.pipeline")
    assert _cycles(tree_graph) == []


def test_the_product_imports_neither_its_tests_nor_its_benchmarks(tree_graph):
    for module in tree_graph.find_descendants("coordmotion"):
        assert not {d.split(".")[0] for d in tree_graph.find_modules_directly_imported_by(module)} & {"tests", "benchmarks"}, module


def test_the_cycle_finder_finds_a_cycle():
    graph = grimp.ImportGraph()
    for m in ("x.a", "x.b", "x.c"):
        graph.add_module(m)
    graph.add_import(importer="x.a", imported="x.b")
    graph.add_import(importer="x.b", imported="x.c")
    assert _cycles(graph) == []
    graph.add_import(importer="x.c", imported="x.a")
    assert _cycles(graph) == [["x.a", "x.b", "x.c"]]
