"""The stage layering of docs/architecture.md holds: import-linter's contracts in pyproject.toml pass, and bite."""

import shutil
import subprocess
import sys
from pathlib import Path

from import_graph import read_graph

REPO = Path(__file__).resolve().parents[1]
LINT = Path(sys.executable).parent / "lint-imports"


def _lint(root: Path, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(LINT), "--config", str(REPO / "pyproject.toml"), "--no-cache"], cwd=cwd,
                          capture_output=True, text=True, timeout=300, env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"})


def test_import_contracts_are_kept():
    r = _lint(REPO, REPO)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "3 kept, 0 broken" in r.stdout


def test_an_evaluation_module_importing_the_simulator_breaks_a_contract(tmp_path):
    shutil.copytree(REPO / "scod_bench", tmp_path / "scod_bench", ignore=shutil.ignore_patterns("__pycache__"))
    bad = tmp_path / "scod_bench" / "evaluation" / "metrics.py"
    bad.write_text(bad.read_text() + "\n\ndef _leak():\n    from scod_bench.sim.session import SimSession\n")
    r = _lint(tmp_path, tmp_path)
    assert r.returncode != 0
    assert "scod_bench.evaluation.metrics -> scod_bench.sim.session" in r.stdout


def test_every_module_of_the_package_imports():
    code = ("import importlib, pkgutil, scod_bench\n"
            "names = [m.name for m in pkgutil.walk_packages(scod_bench.__path__, 'scod_bench.')"
            " if not m.name.endswith('__main__')]\n"
            "for n in names:\n    importlib.import_module(n)\nprint(len(names))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert int(r.stdout) >= 50


def test_the_package_top_level_holds_only_stage_subpackages():
    top = sorted(p.name for p in (REPO / "scod_bench").iterdir() if p.name != "__pycache__")
    assert top == ["__init__.py", "catalogue", "cli", "core", "data", "evaluation", "generation", "models", "sim",
                   "tools"]


def test_no_import_circle_in_the_package_even_through_imports_inside_functions():
    assert read_graph(REPO / "scod_bench").cycles(with_lazy=True) == []


def test_imports_inside_functions_are_only_of_modules_that_bring_in_a_heavy_or_optional_library():
    g = read_graph(REPO / "scod_bench")
    light = [(m, line, t[0]) for m, line, t in g.lazy
             if t[0].startswith("scod_bench") and not any(g.heavy(x) for x in t)]
    assert light == [], f"import these at the top of the module: {light}"


def test_a_circle_or_a_light_import_inside_a_function_is_found(tmp_path):
    shutil.copytree(REPO / "scod_bench", tmp_path / "scod_bench", ignore=shutil.ignore_patterns("__pycache__"))
    manifest = tmp_path / "scod_bench" / "data" / "manifest.py"
    manifest.write_text(manifest.read_text() + "\n\ndef _back():\n    from scod_bench.data.release import load_release\n")
    metrics = tmp_path / "scod_bench" / "evaluation" / "metrics.py"
    metrics.write_text(metrics.read_text() + "\n\ndef _late():\n    from scod_bench.core.atomic import write_atomic\n")
    g = read_graph(tmp_path / "scod_bench")
    assert any({"scod_bench.data.manifest", "scod_bench.data.release"} <= set(c) for c in g.cycles(with_lazy=True))
    assert g.cycles(with_lazy=False) == []
    light = {(m, t[0]) for m, _, t in g.lazy if t[0].startswith("scod_bench") and not any(g.heavy(x) for x in t)}
    assert light == {("scod_bench.evaluation.metrics", "scod_bench.core.atomic")}
