"""The one module that unpickles: quadsweep's own training files, and a checkpoint its user
vouches for.

Python's pickle (SB3's loader uses it, and SBX pickles a whole policy) runs whatever code a
file names. It is used here, and nowhere else in the package, on exactly these files:

- a resume state (``resume_<B>.zip``, ``resume_<B>.pkl``, ``replay_buffer_<B>.pkl``):
  this sweep's trial wrote it in its own out dir, and reads it back to go on
  (:mod:`quadsweep.pipeline.resume`);
- a checkpoint given to ``sweep checkpoint upgrade`` (written by an older quadsweep): its
  user vouches for it by running that command (:func:`upgrade`).

Everything else — a checkpoint a report, a dashboard, ``--controller`` or ``sweep verify``
reads, a record being merged — goes through :mod:`quadsweep.pipeline.checkpoint` or the
store, which read JSON, NumPy arrays with ``allow_pickle=False`` and Parquet only.
"""

from __future__ import annotations

import importlib
import json
import os
import pickle
import shutil
import sys
from contextlib import contextmanager
from pathlib import Path

from quadsweep.pipeline.checkpoint import (
    ACTOR_ENTRY,
    META_ENTRY,
    Checkpoint,
    actor_of_model,
    add_entries,
    algo_of_data,
    checked_names,
    open_zip,
    read_checkpoint,
)
from quadsweep.pipeline.classes import algo_classes

# Where quadsweep's modules were before the quadsweep namespace: a file pickled then names
# its policy class (and its schedules) by these paths.
OLD_MODULES = {
    "pipelines": "quadsweep.pipeline",
    "pipelines.sbx_rollout": "quadsweep.pipeline.sbx_rollout",
    "pipelines.schedules": "quadsweep.pipeline.schedules",
}


@contextmanager
def old_module_paths():
    """The module paths of before the quadsweep namespace, importable for the length of the
    block (a trusted load only)."""
    added = []
    for old, new in OLD_MODULES.items():
        if old not in sys.modules:
            sys.modules[old] = importlib.import_module(new)
            added.append(old)
    try:
        yield
    finally:
        for old in added:
            sys.modules.pop(old, None)


def load_pickle(path: Path):
    """A pickle this sweep wrote (a resume state's generators, noise and env)."""
    with open(path, "rb") as fh, old_module_paths():
        return pickle.load(fh)


def load_model(cls, path: Path, **kwargs):
    """A model zip this sweep wrote, by SB3's (or SBX's) loader, which unpickles."""
    with old_module_paths():
        return cls.load(path, device="cpu", **kwargs)


def load_replay_buffer(model, path: Path) -> None:
    """A replay buffer this sweep wrote, into ``model`` (SB3 pickles it)."""
    with old_module_paths():
        model.load_replay_buffer(path)


def upgrade(path: str | Path) -> Checkpoint:
    """Add quadsweep's entries to a checkpoint that lacks them, loading it with SB3's loader
    (which runs its pickles: only for a file its user trusts); the zip is rewritten under a
    temporary name and renamed. Idempotent."""
    from quadsweep.store.outdir import out_dir_of_checkpoint

    path = Path(path)
    where = f"controller {path}"
    with open_zip(path) as z:
        names = checked_names(z, where)
        if META_ENTRY in names and ACTOR_ENTRY in names:
            return read_checkpoint(path)
        backend, algo = algo_of_data(json.loads(z.read("data")), where)
    model = load_model(algo_classes(backend)[algo], path)
    actor = actor_of_model(model, algo)
    found = out_dir_of_checkpoint(path)
    spec_file = found[0].spec_file(found[1]) if found else None
    spec = json.loads(spec_file.read_text()) if spec_file and spec_file.is_file() else None
    tmp = path.with_name(f".{path.name}.upgrade.tmp")
    shutil.copyfile(path, tmp)
    add_entries(tmp, actor, algo, backend, spec)
    os.replace(tmp, path)
    return read_checkpoint(path)
