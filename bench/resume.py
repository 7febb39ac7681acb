"""What the bit-for-bit resume state costs (:mod:`quadsweep.pipeline.resume`): one trial of
the quickstart's recipe (``grids/quickstart.yaml``'s first trial: SBX TD3 64x64, 240k steps,
12 checkpoints), trained with every resume-state save timed, against its training time.

Reports the seconds (wall and CPU) spent saving resume states over the trial, their share
of its training time (the goal: at most 10%), and the disk of the largest state (the last:
only the latest is kept). ``--steps`` shortens the trial (the share grows with the buffer:
the recipe's own length is the figure).

Usage: ``python -m bench.resume [--json] [--steps N]``; the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

import quadsweep.pipeline.train as T
from bench.common import report
from quadsweep.store.outdir import resume_files
from quadsweep.sweep.grid import load_grid

GRID = Path(__file__).resolve().parent.parent / "grids" / "quickstart.yaml"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--steps", type=int, default=None, help="steps to train (default: the recipe's)")
    args = parser.parse_args()
    spec = next(s for s in load_grid(GRID).trials if not s.is_baseline)
    if args.steps:
        spec = dataclasses.replace(spec, total_steps=args.steps - args.steps % spec.checkpoints)
    saves: list[tuple[float, float]] = []
    sizes: list[int] = []
    original = T.save_state

    def timed_save(model, directory, step, algo):
        wall, cpu = time.perf_counter(), time.process_time()
        original(model, directory, step, algo)
        saves.append((time.perf_counter() - wall, time.process_time() - cpu))
        sizes.append(sum(p.stat().st_size for p in resume_files(directory, step) if p.exists()))

    T.save_state = timed_save
    with tempfile.TemporaryDirectory(prefix="bench-resume-") as tmp:
        wall, cpu = time.perf_counter(), time.process_time()
        T.train(spec, Path(tmp), on_checkpoint=lambda step, model, time: None)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    save_wall = sum(s[0] for s in saves)
    save_cpu = sum(s[1] for s in saves)
    report(
        {
            "trial": f"{spec.algo} {'x'.join(map(str, spec.layers))} {spec.backend}",
            "total_steps": spec.total_steps,
            "resume_states": len(saves),
            "train_wall_s": round(wall, 1),
            "train_cpu_s": round(cpu, 1),
            "save_wall_s": round(save_wall, 2),
            "save_cpu_s": round(save_cpu, 2),
            "save_share_of_training_wall": round(save_wall / wall, 4),
            "largest_state_mb": round(max(sizes) / 1e6, 1),
            "last_save_wall_s": round(saves[-1][0], 2),
        },
        args.json,
    )


if __name__ == "__main__":
    main()
