"""A recipe: a trial's spec without its seed. The trials that differ only by seed are one
recipe's seeds, and the report's seed statistics group them by :func:`recipe_key`, named by
:func:`recipe_label`."""

from __future__ import annotations

import functools
import hashlib
import json

from quadsweep.env.params import get_preset
from quadsweep.pipeline.spec import TrialSpec


def _recipe_spec(row: dict) -> dict:
    spec = json.loads(row["spec_json"])
    for key in ("seed", "identity"):
        spec.pop(key, None)
    return spec


@functools.lru_cache(maxsize=4096)
def _recipe_key_of(spec_json: str) -> str:
    return json.dumps(_recipe_spec({"spec_json": spec_json}), sort_keys=True)


def recipe_key(row: dict) -> str:
    """A trial's spec without its seed: the trials that differ only by seed share it (one
    parse per distinct spec: a report asks it of every evaluation row)."""
    return _recipe_key_of(row["spec_json"])


# Training fields a label names when a recipe sets them (their canonical spec omits defaults):
# recipes that differ only in their reward or schedule are otherwise told apart by the hash alone.
LABELLED_FIELDS = (
    ("reward", "reward"),
    ("overshoot_penalty", "overshoot"),
    ("overshoot_measure", "measured"),
    ("action_rate_penalty", "action rate"),
    ("stl_reward_weight", "stl shaping"),
    ("lr_schedule", "lr"),
    ("train_flight_s", "flights"),
)


def recipe_label(row: dict) -> str:
    """A recipe's readable name: the network, what it observes and trains under (a mixture
    with its weights), the labelled fields it sets, and the hash of its seedless spec."""
    label = f"{row['algo']} {row['layers']} {row['obs']}"
    spec = _recipe_spec(row)
    if row["train_condition"] != "nominal":
        trial = TrialSpec.from_stored(json.loads(row["spec_json"]))
        label += f" trained {trial.training.label(get_preset(trial.model))}"
    for key, name in LABELLED_FIELDS:
        value = spec.get(key)
        if value not in (None, 0, "tracking"):
            label += f" {name} {value:g}" if isinstance(value, float) else f" {name} {value}"
    key = json.dumps(spec, sort_keys=True)
    return f"{label} [{hashlib.sha256(key.encode()).hexdigest()[:6]}]"
