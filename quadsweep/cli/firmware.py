"""``sweep export-c CHECKPOINT --out DIR``: a checkpoint's network as a C controller app for
the Crazyflie firmware (quadsweep.firmware)."""

from __future__ import annotations

from pathlib import Path

import typer

from quadsweep.cli.errors import reports_bad_input


@reports_bad_input
def export_c(
    checkpoint: Path = typer.Argument(
        ..., help="a checkpoint zip (<out>/trials/<id>/checkpoints/step_N.zip)"
    ),
    out: Path = typer.Option(Path("runs/firmware"), "--out", help="the app's directory"),
) -> None:
    """The checkpoint's network as C99 (bit-exact weights, float only, static buffers) inside an
    out-of-tree controller app for the Crazyflie firmware."""
    from quadsweep.firmware.export import export_checkpoint

    policy = export_checkpoint(checkpoint, out)
    layers = "x".join(map(str, policy.layers))
    typer.echo(
        f"wrote {out}: {layers} {policy.activation} network observing {policy.obs_set} "
        f"({policy.obs_dim} inputs); build it with `make -C {out} CRAZYFLIE_BASE=/path/to/crazyflie-firmware`"
    )
