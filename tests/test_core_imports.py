"""Everything downstream of the simulator imports without SAPIEN (core install)."""

import subprocess
import sys

PURE_MODULES = ["scod_bench.catalogue", "scod_bench.sim.layout", "scod_bench.sim.start", "scod_bench.sim.state",
                "scod_bench.generation.label", "scod_bench.generation.tuple_io", "scod_bench.core.tuples", "scod_bench.core.seeding", "scod_bench.cli",
                "scod_bench.evaluation.rle", "scod_bench.evaluation.metrics", "scod_bench.evaluation.predictions", "scod_bench.evaluation.evaluate",
                "scod_bench.evaluation.leaderboard", "scod_bench.data.download", "scod_bench.tools.show", "scod_bench.data.publish"]


def test_pure_modules_do_not_import_the_simulator():
    code = ("import sys\n" + "".join(f"import {m}\n" for m in PURE_MODULES)
            + "bad = [m for m in ('sapien', 'mani_skill', 'torch', 'gymnasium') if m in sys.modules]\n"
            + "print(','.join(bad))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == ""


def test_core_dependencies_import_together():
    code = "import datasets, pyarrow, pycocotools.mask, cv2, numpy; print(datasets.__version__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr


def test_model_training_and_prediction_do_not_import_the_simulator():
    mods = ["scod_bench.models", "scod_bench.models.naive", "scod_bench.models.flownet_s", "scod_bench.models.raft",
            "scod_bench.models.train", "scod_bench.models.predict"]
    code = ("import sys\n" + "".join(f"import {m}\n" for m in mods)
            + "print(','.join(m for m in ('sapien', 'mani_skill', 'gymnasium') if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == ""
