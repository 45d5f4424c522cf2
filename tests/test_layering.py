"""The layers inside fdi_gym import one way: plants -> faults -> simulation -> specs -> envs
(and datasets beside envs); nothing below imports anything above it (docs/architecture.md).
fdi_gym, the installed package, imports nothing of the repository's baselines and
leaderboard, which sit on top of it."""

from __future__ import annotations

import ast
from pathlib import Path

import fdi_gym

ROOT = Path(fdi_gym.__file__).resolve().parent
#: Layer of each part of the package, lowest first; a module may import its own layer and
#: the ones below. ``metrics`` (the scorer) stays importable from everywhere for BenchmarkZone;
#: ``distributed`` (the way to Ray) imports nothing of the package.
LAYERS = {
    "_jit": 0,
    "distributed": 0,
    "plants": 1,
    "faults": 2,
    "simulation": 3,
    "specs": 4,
    "envs": 5,
    "datasets": 5,
    "metrics": 0,
    "benchmark": 6,
    "detectors": 6,
    "__init__": 5,
    "rendering": 5,
    "viz": 6,
}


def part(module: str) -> str:
    return module.split(".")[1] if module.count(".") else "__init__"


def imports(path: Path, package: str = "fdi_gym") -> list[str]:
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append(node.module)
        elif isinstance(node, ast.Import):
            found.extend(alias.name for alias in node.names)
    return [name for name in found if name == package or name.startswith(package + ".")]


def test_no_module_imports_a_layer_above_its_own():
    upward = []
    for path in ROOT.rglob("*.py"):
        relative = path.relative_to(ROOT).with_suffix("")
        module = "fdi_gym." + ".".join(relative.parts)
        own = LAYERS[part(module.removesuffix(".__init__"))]
        tree = path.read_text(encoding="utf-8")
        for name in imports(path):
            target = LAYERS[part(name)] if name != "fdi_gym" else LAYERS["__init__"]
            # Type-only imports (under TYPE_CHECKING) are annotations, not a dependency.
            type_only = f"if TYPE_CHECKING:\n    from {name} import" in tree
            if target > own and not type_only:
                upward.append(f"{module} imports {name}")
    assert upward == []


def test_fdi_gym_imports_nothing_of_baselines_or_the_leaderboard():
    # The detector protocol and its batch base (fdi_gym.detectors) included: the baselines
    # use them, never the other way round.
    above = [
        f"{path.relative_to(ROOT)} imports {name}"
        for path in ROOT.rglob("*.py")
        for package in ("baselines", "leaderboard")
        for name in imports(path, package)
    ]
    assert above == []


def test_plants_know_nothing_of_faults():
    for path in (ROOT / "plants").glob("*.py"):
        allowed = ("fdi_gym.plants", "fdi_gym._jit")
        assert not [name for name in imports(path) if not name.startswith(allowed)], path


def test_the_reference_detectors_that_need_no_torch_do_not_import_it():
    """Each chunk of the leaderboard starts a fresh detector process, and an import of torch
    costs about a second there: the CUSUM and never-alarm references, which use numpy only,
    must not pull it in through ``baselines.common`` (whose package re-exports are lazy)."""
    import subprocess
    import sys

    code = (
        "import sys; import baselines.reference.cusum, baselines.reference.trivial; "
        "import baselines.reference.cusum_three_tanks, baselines.common.detector_io; "
        "import fdi_gym.detectors; print('torch' in sys.modules)"
    )
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
        cwd=ROOT.parent,
    )
    assert done.stdout.strip() == "False"


def test_baselines_common_re_exports_resolve_and_unknown_names_raise():
    import importlib

    import pytest

    common = importlib.import_module("baselines.common")
    assert set(common.__all__) <= set(dir(common))
    assert callable(common.fit_thresholds)  # a numpy-only one, resolved on first use
    with pytest.raises(AttributeError, match="no attribute 'not_there'"):
        _ = common.not_there


# -- the leaderboard: one way through -------------------------------------------------------------
LEADERBOARD = ROOT.parent / "leaderboard"
#: The evaluator's layers, lowest first (docs/architecture.md): a module of one layer imports
#: only from the layers below it. Modules not listed (sandbox, protocol, specs, store, ...) are
#: helpers; ``store`` and ``board`` import nothing of these layers but ``records``.
EVALUATOR_LAYERS = {
    "records": 0,
    "chunk": 1,
    "results": 1,
    "prepare": 2,
    "engine": 3,
    "evaluate": 4,
    "viewer": 4,
    "__main__": 5,
}


def leaderboard_imports(path: Path) -> list[tuple[str, str | None, int]]:
    """``(module, name, line)`` of every import of a leaderboard module in ``path``, at any
    depth (a function's lazy import included): ``name`` is the imported name of a ``from``
    import (``from leaderboard import protocol`` counts as the module ``leaderboard.protocol``),
    None for a plain ``import``."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.level:
            raise AssertionError(f"{path.name}:{node.lineno}: a relative import")
        if isinstance(node, ast.ImportFrom) and node.module == "leaderboard":
            found += [(f"leaderboard.{a.name}", None, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("leaderboard."):
            found += [(node.module, a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.Import):
            found += [
                (a.name, None, node.lineno) for a in node.names if a.name.startswith("leaderboard.")
            ]
    return found


def leaderboard_graph() -> dict[str, set[str]]:
    """Module (short name) -> the leaderboard modules it imports; a sub-package (the board)
    counts as one module, the union of its files' imports of the others."""
    graph: dict[str, set[str]] = {}
    for path in sorted(LEADERBOARD.rglob("*.py")):
        name = path.stem if path.parent == LEADERBOARD else path.parent.name
        targets = {
            module.removeprefix("leaderboard.").split(".")[0]
            for module, _, _ in leaderboard_imports(path)
        }
        graph.setdefault(name, set()).update(targets - {name})
    return graph


def test_no_private_name_is_imported_across_leaderboard_modules():
    private = [
        f"{path.relative_to(LEADERBOARD)}:{line} imports {name} from {module}"
        for path in sorted(LEADERBOARD.rglob("*.py"))
        for module, name, line in leaderboard_imports(path)
        if (name or module.rsplit(".", 1)[-1]).startswith("_")
        and module.rsplit(".", 1)[-1] != "__main__"
    ]
    assert private == []


def test_the_leaderboard_modules_import_one_another_without_a_circle():
    graph = leaderboard_graph()
    circles = []

    def visit(module: str, path: list[str]) -> None:
        for target in sorted(graph.get(module, ())):
            if target in path:
                circles.append(" -> ".join([*path[path.index(target) :], target]))
            elif target in graph:
                visit(target, [*path, target])

    for module in graph:
        visit(module, [module])
    assert circles == []


def test_the_evaluator_layers_import_downwards_only():
    graph = leaderboard_graph()
    upward = [
        f"{module} imports {target}"
        for module, targets in graph.items()
        for target in targets
        if module in EVALUATOR_LAYERS
        and target in EVALUATOR_LAYERS
        and EVALUATOR_LAYERS[target] >= EVALUATOR_LAYERS[module]
    ]
    # The helpers below the layers (store, board, references, ...) import at most the records.
    upward += [
        f"{module} imports {target}"
        for module, targets in graph.items()
        if module not in EVALUATOR_LAYERS and module != "__init__"
        for target in targets
        if target in EVALUATOR_LAYERS and target != "records"
    ]
    assert upward == []
    assert graph["store"] & set(EVALUATOR_LAYERS) <= {"records"}
    assert graph["board"] & set(EVALUATOR_LAYERS) <= {"records"}


def test_the_layering_checks_see_a_circle_and_a_private_import(tmp_path: Path):
    """The checks above parse imports: a lazy import inside a function counts."""
    path = tmp_path / "engine.py"
    path.write_text("def f():\n    from leaderboard.evaluate import _run_one\n")
    assert leaderboard_imports(path) == [("leaderboard.evaluate", "_run_one", 2)]
