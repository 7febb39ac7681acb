"""A checkpoint's policy, read without running any code from the file.

An SB3 or SBX checkpoint zip keeps its model in ``data``, a JSON document whose non-JSON
values are cloudpickled: SB3's ``load`` runs whatever they contain, and SBX pickles its
whole policy there, weights included. So a checkpoint that a user names
(``--controller PATH.zip``), or that a report, a dashboard or a verifier reads, is never
given to SB3's loader. quadsweep writes two entries of its own into every checkpoint zip,
and reads only those (or, in a plain SB3 zip, its torch state dict, with
``torch.load(weights_only=True)``):

| entry | holds | read with |
|---|---|---|
| ``quadsweep.json`` | format, algorithm, backend, sizes, activations, the spec | ``json.loads`` |
| ``actor.npz`` | the deterministic actor, float32 ``W0, b0, W1, ...`` | ``np.load(allow_pickle=False)`` |

A zip with an entry that SB3, SBX or quadsweep never writes, or a name that leaves its
directory, is refused before anything is read. An SBX zip without ``actor.npz`` (written
before checkpoints carried it) holds its weights only in pickled form: ``sweep checkpoint
upgrade`` adds the entries to a file its user trusts (:func:`quadsweep.pipeline.trusted.upgrade`).

The deterministic actor of every algorithm is the same small function, :class:`MlpActor`:
dense layers with ReLU (or tanh) between them, then tanh (TD3, DDPG, SAC's mean through its
squashing) or nothing (PPO's mean; the controller clips it to [-1, 1]). A trial's
evaluation runs this function on the weights it extracts from the live model
(:func:`actor_of_model`), so the figures of a checkpoint are the same whether it is judged
during training, from its file, or by ``sweep verify``.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path, PurePosixPath
from typing import Any, NamedTuple

import numpy as np

from quadsweep.errors import InputError
from quadsweep.pipeline.algorithms import ALGORITHMS, ActorKind, algorithm

FORMAT = 1
META_ENTRY = "quadsweep.json"
ACTOR_ENTRY = "actor.npz"
# Every entry SB3 (2.x) and SBX write into a model's zip, and ours.
SB3_ENTRIES = frozenset(
    {
        "data",
        "pytorch_variables.pth",
        "policy.pth",
        "actor.optimizer.pth",
        "critic.optimizer.pth",
        "ent_coef_optimizer.pth",
        "policy.optimizer.pth",
        "_stable_baselines3_version",
        "system_info.txt",
    }
)
ALLOWED_ENTRIES = SB3_ENTRIES | {META_ENTRY, ACTOR_ENTRY}
ACTIVATIONS = ("relu", "tanh")
OUTPUTS = ("tanh", "identity")  # after the last layer: squashed (TD3, DDPG, SAC) or PPO's mean
# The policy class's module in ``data`` -> algorithm (PPO's torch policy lives in ``common``;
# a DDPG zip reads as TD3: the same policy class).
_MODULE_ALGOS = {
    "sac": "sac",
    "td3": "td3",
    "ddpg": "ddpg",
    "ppo": "ppo",
    "common": "ppo",
    "crossq": "crossq",
    "tqc": "tqc",
}
# quadsweep's SBX policies (quadsweep.pipeline.sbx_rollout) name their algorithm in ``data``.
# Checkpoints written before the quadsweep namespace name the module's old path.
FAST_SBX_MODULES = ("quadsweep.pipeline.sbx_rollout", "pipelines.sbx_rollout")


class MlpActor(NamedTuple):
    """A deterministic policy: ``output(W_k @ ... act(W_0 @ x + b_0) ... + b_k)``, float32."""

    weights: tuple[np.ndarray, ...]  # [in, out] each
    biases: tuple[np.ndarray, ...]  # [out] each
    activation: str = "relu"
    output: str = "tanh"

    @property
    def obs_dim(self) -> int:
        return int(self.weights[0].shape[0])

    @property
    def layers(self) -> tuple[int, ...]:
        return tuple(int(w.shape[1]) for w in self.weights[:-1])

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, dtype=np.float32)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = x @ w + b
            if i < last:
                x = np.maximum(x, np.float32(0)) if self.activation == "relu" else np.tanh(x)
        return np.tanh(x) if self.output == "tanh" else x


class Checkpoint(NamedTuple):
    """What a checkpoint zip says about itself, read safely."""

    actor: MlpActor
    algo: str
    backend: str
    spec: dict[str, Any] | None  # the trial's canonical spec, when quadsweep wrote the zip


def check_actor(actor: MlpActor, where: str) -> MlpActor:
    if actor.activation not in ACTIVATIONS or actor.output not in OUTPUTS:
        raise InputError(f"{where}: unknown activation {actor.activation!r} or output {actor.output!r}")
    if not actor.weights or len(actor.weights) != len(actor.biases):
        raise InputError(f"{where}: expected as many weight matrices as bias vectors, at least one")
    width = actor.weights[0].shape[0] if actor.weights[0].ndim == 2 else -1
    for i, (w, b) in enumerate(zip(actor.weights, actor.biases, strict=True)):
        if w.ndim != 2 or b.shape != (w.shape[1],) or w.shape[0] != width:
            raise InputError(f"{where}: layer {i} has shapes {w.shape} and {b.shape}, which do not chain")
        if w.dtype != np.float32 or b.dtype != np.float32:
            raise InputError(f"{where}: layer {i} is {w.dtype}, expected float32")
        width = w.shape[1]
    if width != 3:
        raise InputError(f"{where}: the actor outputs {width} values, expected 3 (p, q, r)")
    return actor


# --- from a live model -------------------------------------------------------------------


def _is_sbx(model) -> bool:
    return any(c.__module__.startswith("sbx.") for c in type(model.policy).__mro__)


def _dense_chain(params: dict, names: list[str]) -> tuple[tuple, tuple]:
    ws = tuple(np.asarray(params[n]["kernel"], dtype=np.float32) for n in names)
    bs = tuple(np.asarray(params[n]["bias"], dtype=np.float32) for n in names)
    return ws, bs


def _numbered_modules(params: dict, kind: str) -> list[str]:
    """Flax's auto-named submodules ``kind_0, kind_1, ...``, in order."""
    return sorted((k for k in params if k.startswith(f"{kind}_")), key=lambda k: int(k.split("_")[1]))


def _sbx_actor(model, algo: str) -> MlpActor:
    kind = algorithm(algo).actor
    state = model.policy.actor_state
    if kind is ActorKind.RENORMED_GAUSSIAN:
        return _renormed_actor(model.policy, state.params, state.batch_stats)
    params = state.params["params"]
    dense = _numbered_modules(params, "Dense")
    if kind is ActorKind.SQUASHED_GAUSSIAN:  # hidden layers, then the mean and the log-std heads
        ws, bs = _dense_chain(params, dense[:-1])
        return MlpActor(ws, bs, "relu", "tanh")
    ws, bs = _dense_chain(params, dense)
    return MlpActor(ws, bs, "relu", "identity" if kind is ActorKind.GAUSSIAN_MEAN else "tanh")


def _renormed_actor(policy, params: dict, stats: dict) -> MlpActor:
    """CrossQ's actor, its batch renorm layers folded into the dense layer after each.

    At inference a batch renorm layer is the affine map ``x s + t`` of its running statistics,
    ``s = scale / sqrt(var + eps)`` and ``t = bias - mean s``, so the dense layer after it,
    ``(x s + t) W + b``, is the dense layer ``x (s W) + (t W + b)``: the same MlpActor as
    SAC's, up to float32 rounding. Without ``batch_norm_actor`` SBX keeps one unused layer,
    and the chain is SAC's."""
    from sbx.common.jax_layers import BatchRenorm

    dense = _numbered_modules(params, "Dense")[:-1]  # the log-std head is last
    ws, bs = _dense_chain(params, dense)
    if not policy.batch_norm_actor:
        return MlpActor(ws, bs, "relu", "tanh")
    eps = np.float64(BatchRenorm.epsilon)
    norms = _numbered_modules(params, "BatchRenorm")
    if len(norms) != len(dense):
        raise ValueError(f"crossq actor: {len(norms)} batch renorm layers before {len(dense)} dense ones")
    folded_w, folded_b = [], []
    for norm, w, b in zip(norms, ws, bs, strict=True):
        var = np.asarray(stats[norm]["var"], dtype=np.float64)
        mean = np.asarray(stats[norm]["mean"], dtype=np.float64)
        s = np.asarray(params[norm]["scale"], dtype=np.float64) / np.sqrt(var + eps)
        t = np.asarray(params[norm]["bias"], dtype=np.float64) - mean * s
        w64 = w.astype(np.float64)
        folded_w.append((s[:, None] * w64).astype(np.float32))
        folded_b.append((t @ w64 + b).astype(np.float32))
    return MlpActor(tuple(folded_w), tuple(folded_b), "relu", "tanh")


def _linear_chain(state: dict[str, np.ndarray], prefixes: list[str]) -> tuple[tuple, tuple]:
    ws = tuple(np.ascontiguousarray(state[f"{p}.weight"].T, dtype=np.float32) for p in prefixes)
    bs = tuple(np.asarray(state[f"{p}.bias"], dtype=np.float32) for p in prefixes)
    return ws, bs


def _numbered(state: dict, prefix: str) -> list[str]:
    """The linear layers ``prefix.<i>`` of a torch Sequential, in order."""
    found = {int(k[len(prefix) + 1 :].split(".")[0]) for k in state if k.startswith(prefix + ".")}
    return [f"{prefix}.{i}" for i in sorted(found) if f"{prefix}.{i}.weight" in state]


def _sb3_actor(state: dict[str, np.ndarray], algo: str, where: str) -> MlpActor:
    """The actor of an SB3 policy's state dict (parameter names as SB3 2.x writes them)."""
    kind = algorithm(algo).actor
    try:
        if kind is ActorKind.GAUSSIAN_MEAN:
            ws, bs = _linear_chain(state, [*_numbered(state, "mlp_extractor.policy_net"), "action_net"])
            return MlpActor(ws, bs, "relu", "identity")
        if kind is ActorKind.SQUASHED_GAUSSIAN:
            ws, bs = _linear_chain(state, [*_numbered(state, "actor.latent_pi"), "actor.mu"])
            return MlpActor(ws, bs, "relu", "tanh")
        ws, bs = _linear_chain(state, _numbered(state, "actor.mu"))
        return MlpActor(ws, bs, "relu", "tanh")
    except KeyError as exc:
        missing = exc.args[0]
        raise InputError(f"{where}: no {missing} in its policy's weights; not an SB3 {algo} policy") from None


def actor_of_model(model, algo: str) -> MlpActor:
    """The deterministic actor of a live SB3 or SBX model (a copy of its weights)."""
    if _is_sbx(model):
        return check_actor(_sbx_actor(model, algo), f"{algo} model")
    state = {k: v.detach().cpu().numpy() for k, v in model.policy.state_dict().items()}
    return check_actor(_sb3_actor(state, algo, f"{algo} model"), f"{algo} model")


# --- writing ------------------------------------------------------------------------------


def actor_bytes(actor: MlpActor) -> bytes:
    arrays = {f"W{i}": w for i, w in enumerate(actor.weights)}
    arrays |= {f"b{i}": b for i, b in enumerate(actor.biases)}
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def add_entries(path: Path, actor: MlpActor, algo: str, backend: str, spec: dict | None = None) -> None:
    """Write quadsweep's two entries into a model's zip (``path``, not yet renamed into place)."""
    meta = {
        "format": FORMAT,
        "algo": algo,
        "backend": backend,
        "obs_dim": actor.obs_dim,
        "layers": list(actor.layers),
        "activation": actor.activation,
        "output": actor.output,
        "spec": spec,
    }
    with zipfile.ZipFile(path, "a", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr(META_ENTRY, json.dumps(meta, indent=1, sort_keys=True))
        z.writestr(ACTOR_ENTRY, actor_bytes(actor))


# --- reading ------------------------------------------------------------------------------


def checked_names(z: zipfile.ZipFile, where: str) -> set[str]:
    names = set()
    for info in z.infolist():
        name = info.filename
        pure = PurePosixPath(name)
        if pure.is_absolute() or ".." in pure.parts or "\\" in name or name != pure.name:
            raise InputError(f"{where}: entry {name!r} leaves the checkpoint; refused")
        if name not in ALLOWED_ENTRIES:
            allowed = ", ".join(sorted(ALLOWED_ENTRIES))
            raise InputError(f"{where}: unexpected entry {name!r}; a checkpoint holds only {allowed}")
        names.add(name)
    return names


def algo_of_data(data: dict, where: str) -> tuple[str, str]:
    """(backend, algorithm) from the plain JSON fields of SB3's ``data`` entry."""
    try:
        module = data["policy_class"]["__module__"]
    except (KeyError, TypeError):
        raise InputError(f"{where}: its data names no policy class; not a Stable-Baselines3 zip") from None
    if module in FAST_SBX_MODULES:
        algo = data["policy_class"].get("algo")
        if algo not in ALGORITHMS:
            raise InputError(f"{where}: unsupported policy class from {module}")
        return "sbx", algo
    parts = module.split(".")
    if len(parts) < 2 or parts[0] not in ("stable_baselines3", "sbx") or parts[1] not in _MODULE_ALGOS:
        raise InputError(f"{where}: unsupported policy class from {module}")
    return ("sbx" if parts[0] == "sbx" else "sb3"), _MODULE_ALGOS[parts[1]]


def open_zip(path: Path) -> zipfile.ZipFile:
    where = f"controller {path}"
    if not path.is_file():
        raise InputError(f"{where}: no such file")
    try:
        return zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError) as exc:
        raise InputError(f"{where}: not a readable checkpoint zip ({exc})") from None


def algo_of_zip(path: str | Path) -> tuple[str, str]:
    """(backend, algorithm) that saved a zip, from its JSON alone."""
    path = Path(path)
    where = f"controller {path}"
    with open_zip(path) as z:
        names = checked_names(z, where)
        try:
            if META_ENTRY in names:
                meta = json.loads(z.read(META_ENTRY))
                return meta["backend"], meta["algo"]
            return algo_of_data(json.loads(z.read("data")), where)
        except (KeyError, json.JSONDecodeError, zipfile.BadZipFile, OSError) as exc:
            raise InputError(f"{where}: not a readable checkpoint ({exc})") from None


def _actor_of_npz(raw: bytes, meta: dict, where: str) -> MlpActor:
    with np.load(io.BytesIO(raw), allow_pickle=False) as npz:
        n = len([k for k in npz.files if k.startswith("W")])
        expected = {f"W{i}" for i in range(n)} | {f"b{i}" for i in range(n)}
        if set(npz.files) != expected:
            found = sorted(npz.files)
            raise InputError(f"{where}: {ACTOR_ENTRY} holds {found}, expected {sorted(expected)}")
        ws = tuple(npz[f"W{i}"] for i in range(n))
        bs = tuple(npz[f"b{i}"] for i in range(n))
    return MlpActor(ws, bs, meta.get("activation", "relu"), meta.get("output", "tanh"))


def read_checkpoint(path: str | Path) -> Checkpoint:
    """A checkpoint's actor, algorithm, backend and spec, without unpickling anything."""
    path = Path(path)
    where = f"controller {path}"
    with open_zip(path) as z:
        names = checked_names(z, where)
        try:
            if META_ENTRY in names and ACTOR_ENTRY in names:
                meta = json.loads(z.read(META_ENTRY))
                if meta.get("format") != FORMAT:
                    raise InputError(f"{where}: checkpoint format {meta.get('format')!r}, expected {FORMAT}")
                actor = _actor_of_npz(z.read(ACTOR_ENTRY), meta, where)
                actor = check_actor(actor, where)
                return Checkpoint(actor, meta["algo"], meta["backend"], meta.get("spec"))
            backend, algo = algo_of_data(json.loads(z.read("data")), where)
            if backend == "sbx" or "policy.pth" not in names:
                raise InputError(
                    f"{where}: this {backend} checkpoint keeps its weights only in pickled form "
                    "(written before checkpoints carried actor.npz); if you trust the file, "
                    "`sweep checkpoint upgrade` adds them"
                )
            state = _torch_state(z.read("policy.pth"), where)
        except (KeyError, json.JSONDecodeError, zipfile.BadZipFile, OSError, ValueError) as exc:
            if isinstance(exc, InputError):
                raise
            raise InputError(f"{where}: not a readable checkpoint ({exc})") from None
    return Checkpoint(check_actor(_sb3_actor(state, algo, where), where), algo, backend, None)


def _torch_state(raw: bytes, where: str) -> dict[str, np.ndarray]:
    import torch

    try:
        state = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    except Exception as exc:  # weights_only refuses anything but tensors and plain containers
        raise InputError(f"{where}: policy.pth is not a plain state dict ({type(exc).__name__})") from None
    if not isinstance(state, dict):
        raise InputError(f"{where}: policy.pth is not a state dict")
    return {k: v.numpy() for k, v in state.items() if hasattr(v, "numpy")}


def actor_only(path: str | Path) -> bytes:
    """A checkpoint's zip cut down to quadsweep's two entries (what :func:`read_checkpoint`
    reads, byte for byte): what a sweep's record carries. Its members' stamps are fixed, so
    the same checkpoint gives the same bytes."""
    path = Path(path)
    where = f"controller {path}"
    with open_zip(path) as z:
        names = checked_names(z, where)
        if not {META_ENTRY, ACTOR_ENTRY} <= names:
            raise InputError(
                f"{where}: no {ACTOR_ENTRY}; if you trust the file, `sweep checkpoint upgrade` adds it"
            )
        entries = {name: z.read(name) for name in (META_ENTRY, ACTOR_ENTRY)}
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as z:
        for name, data in entries.items():
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            z.writestr(info, data)
    return buffer.getvalue()
