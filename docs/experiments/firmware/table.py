"""The tables of the experiment ``firmware``, rendered from its result file
(``bench/render.py`` fills each page's block of the same ID)."""

from __future__ import annotations

from bench.tables import md_table, result, slashed, source_of


def firmware_table() -> str:
    """``docs/firmware.md``: ``bench/firmware.py``, the exported C against the policy that was
    judged, and its size and instructions on the Cortex-M4."""
    r = result("firmware")["result"]
    obj, ctl = r["arm_policy_object"], r["arm_controller_object"]
    flips = ", ".join(
        f"{f['clause'].split('_')[0]} of episode {f['episode']} ({f['margin']:.1e})"
        for f in r["closed_loop_flipped"]
    )
    rows = [
        [
            "C against numpy's float32 actor, pre-scaling, max over " + f"{r['inputs']:,} inputs",
            f"{r['c_vs_numpy_max']:.1e}",
        ],
        [
            "C against float64, max; and as a share of the per-input rounding bound",
            f"{r['c_vs_float64_max']:.1e}; {r['c_vs_float64_share_of_bound_max']:.2f}",
        ],
        ["int16 commands against numpy's, max difference", r["int16_max_difference"]],
        [
            "closed loop, 100 easy queries: OK rise / offset / overshoot, Python; C",
            f"{slashed(r['closed_loop_ok_python'])}; {slashed(r['closed_loop_ok_c'])}",
        ],
        [
            "closed loop: largest rate difference along the traces (rad/s)",
            f"{r['closed_loop_rate_gap_max']:.1e}",
        ],
        ["closed loop: verdicts that differ (the Python margin)", flips or "none"],
        [
            "Cortex-M4, `qs_policy.o`: flash (text + data); RAM (data + bss), bytes",
            f"{obj['text'] + obj['data']:,}; {obj['data'] + obj['bss']:,}",
        ],
        [
            "Cortex-M4, the app's `quadsweep_controller.o`: flash; RAM, bytes",
            f"{ctl['text'] + ctl['data']:,}; {ctl['data'] + ctl['bss']:,}",
        ],
        ["emulated (unicorn) against the host C, max", f"{r['arm_vs_host_max']:.1e}"],
        ["instructions per network call (mean of 50)", f"{r['instructions_per_call_mean']:,.0f}"],
        [
            "estimate at 168 MHz, 1 to 2 cycles an instruction; the 500 Hz loop's budget",
            f"{r['us_per_call_estimate'][0]}-{r['us_per_call_estimate'][1]} us; {r['budget_us_500hz']:,} us",
        ],
    ]
    return md_table(["what", "measured"], rows, source_of("firmware"))


TABLES = {
    "firmware": firmware_table,
}
