"""A controller as a user names it: ``pid1``, ``pid2`` or the path of a checkpoint zip, flown
with what its trial observed, was trained under and flew on unless told otherwise."""

from __future__ import annotations

from pathlib import Path

from quadsweep.env.allocation import check_allocation, fly
from quadsweep.env.controllers import Controller
from quadsweep.pipeline.evaluate import controller_for
from quadsweep.pipeline.spec import BASELINES
from quadsweep.pipeline.trial_state import spec_of_checkpoint


def trained_model(source: str, model: str) -> str:
    """The model preset a checkpoint's trial trained on; ``model`` for a PID or a bare zip."""
    trained = None if source in BASELINES else spec_of_checkpoint(Path(source))
    return trained.model if trained else model


def resolve_controller(
    source: str,
    obs: str | None = None,
    train_condition: str | None = None,
    model: str = "paper",
    allocation: str | None = None,
) -> Controller:
    """``pid1``, ``pid2`` or a checkpoint zip as a controller; a checkpoint's observation set,
    training condition, model and allocation come from its trial unless given."""
    trained = None if source in BASELINES else spec_of_checkpoint(Path(source))
    obs_set = obs or (trained.obs if trained else "err3")
    obs_condition = train_condition or (trained.train_condition if trained else "nominal")
    model = trained.model if trained else model
    allocation = check_allocation(allocation or (trained.allocation if trained else "mixer"), "--allocation")
    return fly(controller_for(source, obs_set, obs_condition, model), allocation, model)
