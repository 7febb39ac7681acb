"""``sweep checkpoint show|upgrade``: what a checkpoint zip holds, read safely, and adding the
safe actor entries to one written before checkpoints carried them."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from quadsweep.cli.errors import reports_bad_input

app = typer.Typer(no_args_is_help=True, help="Inspect or upgrade checkpoint zips.")


@app.command("show")
@reports_bad_input
def show(
    path: Annotated[Path, typer.Argument(help="a checkpoint zip")],
    as_json: Annotated[bool, typer.Option("--json", help="one JSON object")] = False,
) -> None:
    """The algorithm, backend and actor of a checkpoint, read without running any of its code."""
    from quadsweep.pipeline.checkpoint import read_checkpoint

    ck = read_checkpoint(path)
    about = {
        "path": str(path),
        "algo": ck.algo,
        "backend": ck.backend,
        "obs_dim": ck.actor.obs_dim,
        "layers": list(ck.actor.layers),
        "activation": ck.actor.activation,
        "output": ck.actor.output,
        "trial_spec": ck.spec,
    }
    if as_json:
        typer.echo(json.dumps(about))
        return
    layers = "x".join(map(str, ck.actor.layers))
    typer.echo(f"{path}: {ck.backend} {ck.algo}, {ck.actor.obs_dim} inputs, {layers}, {ck.actor.activation}")
    if ck.spec:
        typer.echo(f"  trained on obs {ck.spec.get('obs')} under {ck.spec.get('train_condition')}")


@app.command("upgrade")
@reports_bad_input
def upgrade(
    paths: Annotated[list[Path], typer.Argument(help="checkpoint zips, or out dirs to upgrade every one of")],
    trust: Annotated[
        bool, typer.Option("--trust", help="confirm you trust these files: upgrading runs their pickles")
    ] = False,
) -> None:
    """Add the safe actor entries (quadsweep.json, actor.npz) to checkpoints written before
    checkpoints carried them. It loads each with SB3's loader, which runs the file's pickled
    code: only for files you trust (your own sweep's), hence --trust."""
    from quadsweep.errors import InputError
    from quadsweep.pipeline.trusted import upgrade as upgrade_one
    from quadsweep.store.outdir import OutDir

    if not trust:
        raise InputError("--trust: upgrading runs the checkpoint's pickled code; pass it for files you trust")
    zips: list[Path] = []
    for path in paths:
        if path.is_dir():
            out = OutDir(path)
            zips += [z for tid in out.trained_ids() for z in out.checkpoint_steps(tid).values()]
        else:
            zips.append(path)
    for z in zips:
        ck = upgrade_one(z)
        typer.echo(f"{z}: {ck.backend} {ck.algo} {'x'.join(map(str, ck.actor.layers))}")
    typer.echo(f"{len(zips)} checkpoints carry their actor")
