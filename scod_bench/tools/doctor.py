"""Environment check: can this machine generate data? (``scod-bench doctor``)."""

from __future__ import annotations

import platform
import subprocess
import sys
from dataclasses import dataclass, field

from scod_bench.core.versions import _version, mesa_version
from scod_bench.sim.session import VULKAN_FIX


@dataclass
class DoctorReport:
    lines: list[tuple[str, str]] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


def _vulkan_device() -> tuple[str | None, str | None]:
    """(device name, error) as seen by SAPIEN, probed in a subprocess so a crash cannot kill us."""
    code = "from scod_bench.sim.session import check_renderer\nprint(check_renderer())\n"
    try:
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    except subprocess.TimeoutExpired:
        return None, "timed out creating a SAPIEN render system"
    if out.returncode != 0:
        err = (out.stderr.strip().splitlines() or ["unknown error"])[-1]
        return None, err
    return out.stdout.strip().splitlines()[-1], None


def run_doctor() -> DoctorReport:
    rep = DoctorReport()
    rep.lines.append(("python", platform.python_version()))
    for dist in ("torch", "sapien", "mani_skill", "datasets", "pycocotools", "numpy"):
        rep.lines.append((dist, _version(dist) or "not installed"))
    rep.lines.append(("mesa-vulkan-drivers", mesa_version() or "not installed (dpkg)"))
    if _version("sapien") is None or _version("mani_skill") is None:
        rep.problems.append("SAPIEN/ManiSkill missing: `pip install 'scod-bench[sim]'` or run `make setup`")
        rep.lines.append(("vulkan device", "unknown (SAPIEN not installed)"))
    else:
        name, err = _vulkan_device()
        rep.lines.append(("vulkan device", name or f"none ({err})"))
        if name is None:
            rep.problems.append(f"SAPIEN cannot render: {err}" + ("" if VULKAN_FIX in err else f"; {VULKAN_FIX}"))
        else:
            kind = "CPU (llvmpipe/lavapipe)" if "llvmpipe" in name.lower() else "GPU"
            rep.lines.append(("renderer kind", kind))
    rep.lines.append(("generation possible", "yes" if rep.ok else "no"))
    return rep
