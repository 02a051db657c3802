"""The wheel carries what an installed package needs: every subpackage, split specs, catalogue and schemas."""

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel_site(tmp_path_factory) -> Path:
    """The package's wheel, built from the working tree and unpacked into a bare site directory."""
    tmp = tmp_path_factory.mktemp("wheel")
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", str(REPO), "--no-deps", "--no-build-isolation",
                        "-q", "-w", str(tmp / "dist")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    with zipfile.ZipFile(next((tmp / "dist").glob("scod_bench-*.whl"))) as z:
        z.extractall(tmp / "site")
    return tmp / "site"


def _run_installed(site: Path, code: str) -> dict:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=site.parent,
                         env={"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_wheel_ships_split_specs_and_schemas(wheel_site):
    code = ("import json, scod_bench.generation.splits as s, scod_bench.evaluation.predictions as p, scod_bench.evaluation.leaderboard as lb\n"
            "print(json.dumps({'module': s.__file__, 'specs': s.splits_dir().name, 'splits': s.list_splits('v1'),"
            " 'variants': s.list_variants('v1'), 'res256': s.load_spec('test-id', 'v1+res256').resolution,"
            " 'schemas': [p.load_schema()['type'], lb.load_schema()['title']]}))\n")
    got = _run_installed(wheel_site, code)
    assert got["module"].startswith(str(wheel_site))
    assert got["specs"] == "split_specs" and "generation" in got["module"]
    assert set(got["splits"]) == {p.stem for p in (REPO / "splits" / "v1").glob("*.json")} - {"release"}
    assert got["variants"] == ["res256"] and got["res256"] == 256
    assert got["schemas"] == ["object", "scod-bench leaderboard"]


def test_wheel_ships_every_subpackage_of_the_source_tree(wheel_site):
    source = {p.parent.relative_to(REPO).as_posix() for p in (REPO / "scod_bench").rglob("__init__.py")}
    shipped = {p.parent.relative_to(wheel_site).as_posix() for p in wheel_site.rglob("__init__.py")}
    assert source - shipped == set()


def test_installed_wheel_builds_every_registered_model(wheel_site):
    code = ("import json\nfrom scod_bench.models import build_model, list_models\n"
            "names = list_models()\n"
            "print(json.dumps({n: type(build_model(n)).__module__ for n in names}))\n")
    got = _run_installed(wheel_site, code)
    assert {"naive", "flownet-s", "raft"} <= set(got)
    assert all(module.startswith("scod_bench.models.") for module in got.values())
