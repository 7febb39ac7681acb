"""The tables of the experiment ``quickstart``, rendered from its result file
(``bench/render.py`` fills each page's block of the same ID)."""

from __future__ import annotations

from bench.tables import md_table, result, source_of


def quickstart_table() -> str:
    """``make run``'s figures (``bench/quickstart.py``): the report's best network on the
    validation queries and on fresh test queries, PID2 beside it, and each seed's selection."""
    q = result("quickstart")["result"]
    best, val, test = q["best"], q["validation"], q["test"]

    def cols(d):
        return [
            f"{d['ok_rise']:.2f}",
            f"{d['ok_offset']:.2f}",
            f"{d['ok_overshoot']:.2f}",
            f"{d['chatter']:.3f}",
        ]

    def admitted(r):
        return "admitted" if r["admitted"] else "not admitted"

    rows = [
        [
            f"the report's best network (trial `{best['trial_id']}` @ {best['checkpoint_step'] // 1000}k, "
            f"{admitted(best)}), validation queries",
            f"{q['wall_s']:.0f} s",
            *cols(val["network"]),
        ],
        [
            f"the same checkpoint on fresh test queries (`--test-seed {test['test_seed']}`)",
            "",
            *cols(test["network"]),
        ],
        ["PID2, test queries", "", *cols(test["pid2"])],
        *(
            [
                f"a seed's selection: trial `{r['trial_id']}` @ {r['checkpoint_step'] // 1000}k "
                f"({admitted(r)}), validation",
                "",
                *cols(r),
            ]
            for r in q["per_seed"]
        ),
    ]
    header = ["`make run`", "wall time", "OK rise", "OK offset", "OK overshoot", "chatter"]
    return md_table(header, rows, source_of("quickstart"))


TABLES = {
    "quickstart": quickstart_table,
}
