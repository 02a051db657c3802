"""The wheel carries what an installed package needs: split specs, catalogue and schemas."""

import json
import subprocess
import sys
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_wheel_ships_split_specs_and_schemas(tmp_path):
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", str(REPO), "--no-deps", "--no-build-isolation",
                        "-q", "-w", str(tmp_path / "dist")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    wheel = next((tmp_path / "dist").glob("scod_bench-*.whl"))
    site = tmp_path / "site"
    with zipfile.ZipFile(wheel) as z:
        z.extractall(site)
    code = ("import json, scod_bench.splits as s, scod_bench.predictions as p, scod_bench.leaderboard as lb\n"
            "print(json.dumps({'module': s.__file__, 'specs': s.splits_dir().name, 'splits': s.list_splits('v1'),"
            " 'schemas': [p.load_schema()['type'], lb.load_schema()['title']]}))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=tmp_path,
                         env={"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    assert got["module"].startswith(str(site))
    assert got["specs"] == "split_specs"
    assert set(got["splits"]) == {"train", "val", "test-id", "test-gen", "test-gen-scene", "test-gen-object",
                                  "test-gen-fov"}
    assert got["schemas"] == ["object", "scod-bench leaderboard"]
