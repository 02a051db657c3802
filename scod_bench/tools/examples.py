"""``scod-bench examples``: one unambiguous SC-experiment of each outcome.

Searches seeds deterministically (scene seed 0.., tuple seed 0..) with the start
situation that usually yields each outcome, writes ``OUT/<outcome>/`` tuple
directories (see ``tuple_io``) and reuses ones already written.
"""

from __future__ import annotations

import sys
from pathlib import Path

from scod_bench.core.errors import SamplingError, ScodError
from scod_bench.core.tuples import OUTCOMES

SITUATION_FOR = {"identical": "open", "different": "immovable", "moved": "object"}
MAX_SEEDS = 60


def run_examples(out: Path, progress: bool = False, family: str = "apartment") -> dict[str, Path]:
    from scod_bench.generation.experiment import ExperimentConfig, run_sc_experiment
    from scod_bench.generation.tuple_io import read_tuple_dir, write_tuple_dir
    from scod_bench.sim.layout import SceneConfig, build_layout
    from scod_bench.sim.session import SimSession

    out = Path(out)
    done: dict[str, Path] = {}
    for outcome in OUTCOMES:
        d = out / outcome
        try:
            if read_tuple_dir(d).outcome == outcome:
                done[outcome] = d
        except (ScodError, OSError, KeyError, ValueError):
            pass
    todo = [o for o in OUTCOMES if o not in done]
    if not todo:
        if progress:
            print(f"examples: reusing {', '.join(str(p) for p in done.values())}", file=sys.stderr)
        return done
    cfg = ExperimentConfig()
    layout = build_layout(SceneConfig(family, 0))
    session = SimSession(layout, cfg.camera)
    try:
        for outcome in todo:
            for seed in range(MAX_SEEDS):
                layout = build_layout(SceneConfig(family, seed // 10))
                tup = run_sc_experiment(session, layout, seed, cfg, situation=SITUATION_FOR[outcome])
                if progress:
                    print(f"examples: looking for '{outcome}': seed {seed} -> {tup.outcome}"
                          f"{' (ambiguous)' if tup.ambiguous else ''}", file=sys.stderr)
                if tup.outcome == outcome and not tup.ambiguous:
                    done[outcome] = write_tuple_dir(tup, out / outcome, overwrite=True)
                    break
            else:
                raise SamplingError(f"no unambiguous '{outcome}' experiment in {MAX_SEEDS} seeds")
    finally:
        session.close()
    return done
