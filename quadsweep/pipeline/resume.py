"""A trial's resume state: everything its training needs to go on as if it had never
stopped, so that a resumed trial gives an uninterrupted one's checkpoints and rows to the bit.

A checkpoint is evaluated where SB3 reports step N, in the middle of a rollout: nothing
there can be restored without re-entering SB3's loops. The resume state is saved at the
next clean point instead, the start of the next rollout (after the update that follows
step N), where SB3's ``learn`` holds nothing but the model's own state. A trial killed
after checkpoint N but before that point resumes from the one before, and trains to N
again: the same steps give the same checkpoint, so its rows are written again, equal.

| saved | by | what |
|---|---|---|
| ``resume_<B>.zip`` | SB3's ``save`` | weights, optimiser states, counters, the last observation |
| ``replay_buffer_<B>.pkl`` | SB3's ``save_replay_buffer`` | off-policy: the transitions so far |
| ``resume_<B>.pkl`` | pickle | the generators, the action noise, the env mid-episode, the code |

The zip holds SBX's whole policy, its keys among it; the generators are numpy's, torch's,
Python's, the action space's and SBX's model key; the env is the training env with SB3's
wrappers, mid-episode; the code is a fingerprint of what trains.

B is the step of the clean point. The three are written under temporary names, the zip
renamed last (its rename is the commit); only the latest set is kept, and none once the
trial has ended. These files are the
sweep's own: they are read back through :mod:`quadsweep.pipeline.trusted`, the one module
that unpickles (SB3's loader and pickle run code), never a file from elsewhere
(:mod:`quadsweep.pipeline.checkpoint` reads those).

Loading a model re-seeds it (SB3's ``_setup_model`` seeds the generators and the action
space, SBX's resets its key) and ``learn`` resets the action noise: every one is put back
after. When the code that trains differs from the code that saved the state (another
quadsweep, SB3, SBX, JAX or torch), the trial goes on but cannot promise identity: its
row says so (``resume_note``).
"""

from __future__ import annotations

import copy
import functools
import hashlib
import os
import pickle
import random
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch

from quadsweep.pipeline.algorithms import OFF_POLICY
from quadsweep.pipeline.trusted import load_model, load_pickle, load_replay_buffer
from quadsweep.store.atomic import replacing
from quadsweep.store.outdir import RESUME_FILE, resume_files, resume_steps

FORMAT = 1
# What trains: a change of any of these between a kill and its resume voids the promise.
LIBRARIES = ("stable-baselines3", "sbx-rl", "jax", "jaxlib", "flax", "optax", "torch", "numpy", "gymnasium")


_paths = resume_files


@functools.cache
def code_fingerprint() -> str:
    """A hash of quadsweep's own source and the versions of the libraries that train."""
    digest = hashlib.sha256()
    root = Path(__file__).resolve().parents[1]
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    for name in LIBRARIES:
        try:
            digest.update(f"{name}={version(name)}".encode())
        except PackageNotFoundError:
            digest.update(f"{name}=-".encode())
    return digest.hexdigest()[:16]


class Generators(NamedTuple):
    numpy: Any
    torch: Any
    python: Any
    action_space: Any
    jax_key: Any  # SBX's model key, or None


def _generators(model) -> Generators:
    key = getattr(model, "key", None)
    return Generators(
        np.random.get_state(),
        torch.get_rng_state(),
        random.getstate(),
        copy.deepcopy(model.action_space.np_random.bit_generator.state),
        None if key is None else np.asarray(key),
    )


def _restore_generators(model, gens: Generators) -> None:
    np.random.set_state(gens.numpy)
    torch.set_rng_state(gens.torch)
    random.setstate(gens.python)
    model.action_space.np_random.bit_generator.state = gens.action_space
    if gens.jax_key is not None:
        import jax.numpy as jnp

        model.key = jnp.asarray(gens.jax_key)


def latest_state(directory: Path) -> int | None:
    """The step of the latest committed resume state (its zip), None if there is none."""
    return max(resume_steps(directory), default=None)


def save_state(model, directory: Path, step: int, algo: str) -> None:
    """The resume state at clean point ``step``; then the older ones go."""
    zip_path, buffer_path, extras_path = _paths(directory, step)
    extras = {
        "format": FORMAT,
        "step": step,
        "code": code_fingerprint(),
        "generators": _generators(model),
        "action_noise": copy.deepcopy(model.action_noise),
        "env": model.get_env(),
    }
    what = f"the resume state at step {step}"
    with replacing(extras_path, None, what) as tmp:
        with open(tmp, "wb") as fh:
            pickle.dump(extras, fh, protocol=pickle.HIGHEST_PROTOCOL)
    if algo in OFF_POLICY:
        buffer = model.replay_buffer
        needed = sum(v.nbytes for v in vars(buffer).values() if isinstance(v, np.ndarray))
        with replacing(buffer_path, needed, what) as tmp:
            model.save_replay_buffer(tmp)
    # the zip last: its rename commits the state
    with replacing(zip_path, None, what, tmp=zip_path.with_name(f".{zip_path.stem}.tmp.zip")) as tmp:
        model.save(tmp)
    _keep_only(directory, step)


def remove_states(directory: Path) -> None:
    """Remove every resume state (a trial that ended needs none: tens of MB each)."""
    if Path(directory).is_dir():
        _keep_only(directory, None)


def _keep_only(directory: Path, step: int | None) -> None:
    """Remove every resume state but ``step``'s (a crash can leave parts of another)."""
    keep = {p.name for p in _paths(directory, step)} if step is not None else set()
    for entry in os.scandir(directory):
        name = entry.name
        if name in keep:
            continue
        if RESUME_FILE.match(name):
            Path(entry.path).unlink(missing_ok=True)


class Resumed(NamedTuple):
    model: Any
    step: int
    action_noise: Any  # to put back once learn() has reset it
    note: str  # "" when identity holds, else why it may not


def load_state(cls, directory: Path, step: int, algo: str) -> Resumed:
    """The model of a resume state, with its env, buffer and generators as they were."""
    zip_path, buffer_path, extras_path = _paths(directory, step)
    extras = load_pickle(extras_path)
    # No env to load with: SB3 would seed it, and its next reset would draw another episode.
    model = load_model(cls, zip_path, env=None)
    model.set_env(extras["env"], force_reset=False)
    if algo in OFF_POLICY:
        load_replay_buffer(model, buffer_path)
    _restore_generators(model, extras["generators"])
    note = ""
    if extras.get("code") != code_fingerprint():
        note = (
            f"resumed at step {step} under other code than trained it (fingerprint "
            f"{extras.get('code')} -> {code_fingerprint()}): not promised identical to an uninterrupted run"
        )
    return Resumed(model, step, extras["action_noise"], note)
