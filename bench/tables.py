"""The shapes that experiments' tables share: a result by its experiment's name, a markdown table
and its source line, and the cells that several results spell alike (OK columns, a robust
recipe's name, a judged cell of medians with its IQM)."""

from __future__ import annotations

import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXPERIMENTS = ROOT / "docs" / "experiments"


def result(name: str) -> dict:
    return json.loads((EXPERIMENTS / name / "result.json").read_text())


def md_row(*cells: object) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def md_table(header: list[str], rows: list[list[object]], source: str) -> str:
    lines = [md_row(*header), md_row(*["---"] * len(header)), *(md_row(*r) for r in rows)]
    return "\n".join(lines) + f"\n\n{source}\n"


def source_of(name: str) -> str:
    r = result(name)
    when = r.get("recorded", "")[:10]
    if r.get("provenance") == "transcribed":
        how = f"measured {when}, transcribed from the docs of commit e67ce59"
    else:
        how = f"measured {when} at commit `{r['commit']}`, beside: {r.get('beside', 'nothing')}"
    return f"Source: `docs/experiments/{name}/result.json` ({how}); `{r['command']}`."


def ok3(v) -> str:
    """OK rise / offset / overshoot, from a dict or a list of three."""
    if isinstance(v, dict):
        v = [v["ok_rise"], v["ok_offset"], v["ok_overshoot"]]
    return " / ".join(f"{x:g}" if x == 100 else f"{x:.2f}" for x in v)


def slashed(values: list) -> str:
    return " / ".join(map(str, values))


def ratios(d: dict) -> str:
    return ", ".join(f"{k.upper()} {v:.2f}" for k, v in d.items())


def span(v, unit: str = "", fmt: str = "g") -> str:
    """A figure or the range of several runs (a list of two)."""
    if isinstance(v, list):
        return f"{v[0]:{fmt}}–{v[1]:{fmt}}{unit}"
    return f"{v:{fmt}}{unit}"


def spread(d: dict) -> str:
    return f"{d['median']:.2f} [{d['min']:.2f}, {d['max']:.2f}]"


NAMES = {"crossq": "CrossQ", "tqc": "TQC", "droq": "DroQ", "td3": "TD3", "sac": "SAC", "ddpg": "DDPG"}


CONDITION_NAMES = {"nominal": "nominal", "motor_failure": "motor failure (0.2)", "wind": "wind (3 m/s)"}


def recipe_name(label: str) -> str:
    """A robust recipe's label without what every recipe of the grid shares (TD3, 64x64, the
    overshoot shaping, the hash): what it observes, trains under and on which episodes."""
    name = re.sub(r" \[[0-9a-f]+\]$", "", label).replace(" overshoot 2", "")
    name = name.replace(" measured relative", ", overshoot measured relative to the step")
    name = re.sub(r"^td3 (\d+x\d+) (\S+)", lambda m: m[2] if m[1] == "64x64" else f"{m[2]} ({m[1]})", name)
    name = re.sub(r"@([0-9.]+)-([0-9.]+)", r" drawn per episode from [\1, \2]", name)
    name = re.sub(r"@([0-9.]+)", r" at \1", name).replace("motor_failure", "motor failure")
    name = name.replace(" trained ", " trained under ").replace(" lr linear", ", lr falling to 0")
    return re.sub(r"flights (\d+)", r"on \1 s flights", name)


def recipe_label(run: dict, label: str) -> str:
    """A robust recipe's name, with its budget where it is not the grid's."""
    steps = run["recipes"][label].get("total_steps", run.get("total_steps"))
    name = recipe_name(label)
    return name if steps == run.get("total_steps") else f"{name}, {steps // 1000}k steps"


def judged(cell: dict) -> str:
    """OK rise / offset / overshoot (OK sum), medians over seeds, with the sum's IQM and CI."""
    ok = [
        cell[k]["median"] if isinstance(cell[k], dict) else cell[k] for k in ("rise", "offset", "overshoot")
    ]
    total = cell["ok_sum"]
    if not isinstance(total, dict):
        return f"{ok3(ok)} ({total:.1f})"
    lo, hi = total["iqm_ci"]
    return f"{ok3(ok)} ({total['median']:.1f}; IQM {total['iqm']:.1f} [{lo:.1f}, {hi:.1f}])"


def robust_grid_table(name: str) -> str:
    r = result(name)["result"]
    conditions = list(r["pid2"])
    rows = []
    for label, recipe in r["recipes"].items():
        cells = [judged(recipe[c]) for c in conditions]
        rows.append([recipe_label(r, label), *cells, f"{recipe['train_cpu_s_median']:.0f}"])
    rows.append(["PID2", *(judged(r["pid2"][c]) for c in conditions), ""])
    rows.append(
        ["ceiling (best of every controller here)", *(judged(r["ceiling"][c]) for c in conditions), ""]
    )
    header = ["recipe (observes, trained under, episodes)", *(CONDITION_NAMES.get(c, c) for c in conditions)]
    header.append("training CPU-s")
    what = f"{r['query_class']} test queries (seed {r['test_seed']}), allocation {r['allocation']}"
    return md_table(header, rows, f"{what}; median of 5 seeds. " + source_of(name))
