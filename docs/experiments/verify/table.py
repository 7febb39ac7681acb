"""The tables of the experiment ``verify``, rendered from its result file
(``bench/render.py`` fills each page's block of the same ID)."""

from __future__ import annotations

from pathlib import Path

from bench.tables import md_table, result, source_of


def verify_table() -> str:
    """``bench/verify.py``: per controller and clause, the bound, the sampled minimum and
    falsify's worst, the verified share at each split; the box's seconds and tube ratios."""
    r = result("verify")["result"]
    controllers = [k for k in r if isinstance(r[k], dict) and "clauses" in r[k]]
    # every controller of one run is split alike
    splits = sorted(
        int(k.split("_")[1]) for k in r[controllers[0]] if k.startswith("split_") and k.endswith("_parts")
    )
    rows = []
    for controller in controllers:
        c = r[controller]
        name = Path(controller).name
        for key, v in c["clauses"].items():
            shares = " / ".join(f"{v[f'verified_share_split_{n}']:.0%}" for n in splits)
            rows.append(
                [
                    name,
                    key,
                    "lost" if v["lower"] is None else f"{v['lower']:.4f}",
                    v["verdict"],
                    f"{v['sampled_min']:.4f}",
                    f"{v['falsify_worst']:.4f}",
                    shares,
                    c["largest_scale_verified"].get(key) or "none",
                ]
            )
        ratios = c["tube_width_over_spread"]
        used = (
            " / ".join(str(c[f"split_{n}_parts"]) for n in splits)
            + " parts in "
            + " / ".join(f"{c[f'split_{n}_cpu_seconds']:.0f}" for n in splits)
            + " CPU-s"
        )
        rows.append(
            [
                name,
                "(the box)",
                f"{c['box_cpu_seconds']:.1f} CPU-s",
                "enclosure lost"
                if ratios is None
                else f"{c['escaped_samples']} of {c['samples']} samples out",
                "tube/spread "
                + ("none" if ratios is None else ", ".join(f"{a} {x:.1f}" for a, x in ratios.items())),
                "",
                used,
                "",
            ]
        )
    header = [
        "controller",
        "clause",
        "lower bound (one box)",
        "verdict",
        "sampled min",
        "falsify worst",
        "verified share, split " + " / ".join(map(str, splits)),
        "largest scale verified",
    ]
    return md_table(header, rows, source_of("verify"))


TABLES = {
    "verify": verify_table,
}
