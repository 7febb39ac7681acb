"""Render the docs' tables of measured figures from the recorded results
(``docs/experiments/*/result.json``, written by ``bench/record.py``), so that each figure is stated
once: in its result file.

A page holds a table as a block, ``<!-- table:ID -->`` ... ``<!-- /table:ID -->``; this
fills each block from the table function of the same ID. ``make docs`` runs it;
``tests/test_figures.py`` fails when a block is stale or when a table of the README or of
``docs/benchmarks.md`` states a figure that no result file holds.

Usage: ``python -m bench.render [--check]`` (``--check``: exit 1 if a page would change).
"""

from __future__ import annotations

import json
import re
import sys
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXPERIMENTS = ROOT / "docs" / "experiments"
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCK = re.compile(r"(<!-- table:(?P<id>[\w-]+) -->\n)(?P<body>.*?)(<!-- /table:(?P=id) -->)", re.S)


def result(name: str) -> dict:
    return json.loads((EXPERIMENTS / name / "result.json").read_text())


def _row(*cells: object) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def _table(header: list[str], rows: list[list[object]], source: str) -> str:
    lines = [_row(*header), _row(*["---"] * len(header)), *(_row(*r) for r in rows)]
    return "\n".join(lines) + f"\n\n{source}\n"


def _source(name: str) -> str:
    r = result(name)
    when = r.get("recorded", "")[:10]
    if r.get("provenance") == "transcribed":
        how = f"measured {when}, transcribed from the docs of commit e67ce59"
    else:
        how = f"measured {when} at commit `{r['commit']}`, beside: {r.get('beside', 'nothing')}"
    return f"Source: `docs/experiments/{name}/result.json` ({how}); `{r['command']}`."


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
    return _table(header, rows, _source("verify"))


def _ok(v) -> str:
    """OK rise / offset / overshoot, from a dict or a list of three."""
    if isinstance(v, dict):
        v = [v["ok_rise"], v["ok_offset"], v["ok_overshoot"]]
    return " / ".join(f"{x:g}" if x == 100 else f"{x:.2f}" for x in v)


def _slashed(values: list) -> str:
    return " / ".join(map(str, values))


def _ratios(d: dict) -> str:
    return ", ".join(f"{k.upper()} {v:.2f}" for k, v in d.items())


def readme_table() -> str:
    """The README's headline figures, one row per recorded result."""
    q, qual, rob = result("quickstart")["result"], result("quality")["result"], result("robust")["result"]
    des = result("robust-desaturate")["result"]["ok_sum_motor_failure_0.2"]
    ev, fal, utd = result("evaluate")["result"], result("falsify")["result"], result("utd")["result"]
    st, db, cli = result("study-sample")["result"], result("db")["result"], result("cli")["result"]
    wind = rob["ok_sum_under_wind_3"]
    lost = rob["points_lost_by_wind_training"]
    u = utd["updates_per_step_at_256"]
    (minute,) = result("td3-minute-batch128")["result"]["recipes"].values()
    reached = ", at or above both of the paper's best rows" if minute["reaches_paper_best"] else ""
    rows = [
        [
            "`make run`: the report's best network on fresh test queries (OK rise / offset / overshoot)",
            f"{_ok(q['test']['network'])} (PID2 {_ok(q['test']['pid2'])}), in {q['wall_s']:.0f} s",
            "quickstart",
        ],
        [
            "learned controllers, median of 5 seeds, test queries: TD3; SAC",
            f"{_ok(qual['td3'])}; {_ok(qual['sac'])} (the paper's best, SAC: "
            f"{_ok(qual['paper_best_sac'])}), {qual['td3']['train_s_per_seed']} and "
            f"{qual['sac']['train_s_per_seed']} s of training per seed",
            "quality",
        ],
        [
            "under 3 m/s gusts, OK sum: wind-trained against nominal-trained (median of 5 seeds)",
            f"{wind['wind_trained']} against {wind['nominal_trained']} (PID2 {wind['pid2']}); "
            f"{lost['nominal']} points lost nominal, {lost['motor_failure']} under motor failure",
            "robust",
        ],
        [
            "under motor failure (0.2), OK sum of the recipe / PID2: plain mixer against "
            "`allocation: desaturate`",
            f"{des['plain']['recipe']} / {des['plain']['pid2']} against "
            f"{des['desaturate']['recipe']} / {des['desaturate']['pid2']}",
            "robust-desaturate",
        ],
        [
            "one checkpoint's evaluation (100 queries of 20 s, all STL metrics)",
            f"{ev['latest_s']:.2f} s (the original: {ev['original_s']:,} s)",
            "evaluate",
        ],
        [
            "falsification: CMA-ES below random search, same candidates",
            f"{fal['cma_below_random']} of {fal['searches']} searches",
            "falsify",
        ],
        [
            "OK sum and training CPU-s per seed at 1 / 1/2 / 1/4 update per env step "
            "([the bill](docs/bill.md#the-update-to-data-trade-off))",
            f"TD3 {_slashed(u['td3']['ok_sum'])} in {_slashed(u['td3']['train_cpu_s'])} s; "
            f"SAC {_slashed(u['sac']['ok_sum'])} in {_slashed(u['sac']['train_cpu_s'])} s",
            "utd",
        ],
        [
            "the whole study (`grids/paper-fast.yaml`) projected from a 1/8 sample, CPU-hours "
            "([the bill](docs/bill.md))",
            f"**{st['projected_cpu_h']} [95%: {st['projected_cpu_h_ci95'][0]}, "
            f"{st['projected_cpu_h_ci95'][1]}]** (raw {st['raw_cpu_h']}), against the paper's "
            f"{st['paper_cpu_h']:,}; its best, {st['best']['trial']}: {_ok(st['best'])}",
            "study-sample",
        ],
        [
            "TD3 at 16 updates every 32 steps, batch 128, median of 5 seeds, test queries "
            "([the recipes](docs/recipes.md#the-algorithms-since-the-paper))",
            f"{_ok([minute['nominal'][c]['median'] for c in ('rise', 'offset', 'overshoot')])} in "
            f"{minute['train_cpu_s_median']:.0f} CPU-s of training per seed (trials bound to a CPU "
            f"each){reached}",
            "td3-minute-batch128",
        ],
        [
            "training steps per CPU-second, quadsweep's SBX policies over SBX's own",
            _ratios(result("sbx-step")["result"]["ours_over_sbx"]),
            "sbx-step",
        ],
        [
            f"the database at the paper's scale ({db['evaluations']:,} evaluations): full / no-op "
            "ingest / report",
            f"{db['full_ingest_s']} s / {db['noop_ingest_s']} s / {db['report_s']} s",
            "db",
        ],
        ["`sweep --help`, cold", f"{cli['help_s']} s", "cli"],
    ]
    if (EXPERIMENTS / "verify").exists():
        v = result("verify")["result"]
        pid2 = v["pid2"]["clauses"]
        rows.append(
            [
                "`sweep verify`: PID2 on the goals' box, overshoot / offset / rising bounds (rad/s)",
                " / ".join(f"{pid2[k]['lower']:.4f}" for k in ("p.overshoot", "p.offset", "p.rising"))
                + f" in {v['pid2']['box_cpu_seconds']:.1f} CPU-s",
                "verify",
            ]
        )
    if (EXPERIMENTS / "firmware").exists():
        f = result("firmware")["result"]
        obj = f["arm_policy_object"]
        rows.append(
            [
                "`sweep export-c`: the shipped TD3 64x64 err3 network as C on the Cortex-M4 "
                "([flying it](docs/firmware.md)): flash / RAM, instructions a call, against numpy",
                f"{obj['text'] + obj['data']:,} B / {obj['data'] + obj['bss']:,} B, "
                f"{f['instructions_per_call_mean']:,.0f} (est. {f['us_per_call_estimate'][0]:.0f}-"
                f"{f['us_per_call_estimate'][1]:.0f} us at 168 MHz), {f['c_vs_numpy_max']:.1e}",
                "firmware",
            ]
        )
    body = [[w, m, f"[`{name}`](docs/experiments/{name}/result.json)"] for w, m, name in rows]
    return _table(["what", "measured", "source"], body, "").rstrip() + "\n"


def robust_table() -> str:
    """The README's robust controllers, in the paper's layout."""
    t = result("robust")["result"]["table"]
    names = {"nominal": "nominal", "motor_failure": "motor failure (0.2)", "wind": "wind (3 m/s)"}
    rows = []
    for cond, row in t.items():
        cells = [_ok(row[k]) for k in ("nominal_trained", "wind_trained", "mixture", "pid2")]
        if cond == "wind":
            cells[1] = f"**{cells[1]}**"
        rows.append([names[cond], *cells])
    header = ["tested under", "trained nominal", "trained under wind (1.5 m/s)", "mixture of all three"]
    header.append("PID2")
    return _table(header, rows, _source("robust"))


def _span(v, unit: str = "", fmt: str = "g") -> str:
    """A figure or the range of several runs (a list of two)."""
    if isinstance(v, list):
        return f"{v[0]:{fmt}}–{v[1]:{fmt}}{unit}"
    return f"{v:{fmt}}{unit}"


def benchmarks_table() -> str:
    """``docs/benchmarks.md``'s table: the fast benchmarks, with their targets."""
    env, stl, ev = result("env")["result"], result("stl")["result"], result("evaluate")["result"]
    tr, sw, cli = result("train")["result"], result("sweep")["result"], result("cli")["result"]
    q = result("quality")["result"]
    algos = ("td3", "sac", "ppo", "ddpg")
    t = q["target"]
    rows = [
        ["one gymnasium `step()`", _span(env["step_us"], " µs"), f"<= {env['target_step_us']} µs", "env"],
        [
            "the same under `wind` / nominal, same run",
            _span(env["wind_over_nominal_step"]),
            f"<= {env['target_ratio']}",
            "env",
        ],
        [
            "100 x 20 s PID2 rollout (compiled)",
            f"{_span(env['rollout_100x20s_s'], ' s')} (the original: {env['original_s']} s)",
            f"<= {env['target_rollout_s']} s",
            "env",
        ],
        [
            "the same under `wind` / nominal, interleaved",
            _span(env["wind_over_nominal_rollout"]),
            f"<= {env['target_ratio']}",
            "env",
        ],
        ["reference / compiled rollout, same 10 episodes", _span(env["reference_over_compiled"]), "", "env"],
        [
            "observers, 300 (episode, axis) x 2000 samples",
            f"{_span(stl['observers_ms'], ' ms')} (latest best {stl['latest_best_ms']} ms; the original: "
            f"{stl['original_s']} s)",
            f"<= {stl['target_ms']} ms",
            "stl",
        ],
        [
            "the same G/F work: RTAMT / ours",
            f"{_span(stl['rtamt_over_ours'])} (latest {stl['latest_rtamt_over_ours']})",
            f">= {stl['target_rtamt']}",
            "stl",
        ],
        [
            "reference / fast evaluator, 1 x 400 samples",
            f"{_span(stl['reference_over_fast'], fmt=',')} (latest {stl['latest_reference_over_fast']:,})",
            "",
            "stl",
        ],
        ["time per sample, windows 10x longer / normal", f"{stl['windows_10x_per_sample']}", "flat", "stl"],
        [
            "one checkpoint's evaluation, 64x64x64x64 SAC, 100 queries",
            f"{_span(ev['seconds'], ' s', '.2f')} (inference {ev['inference_s']} s, simulation "
            f"{ev['simulation_s']} s, STL {ev['stl_s']} s)",
            f"<= {ev['target_s']} s",
            "evaluate",
        ],
        [
            "SAC steps/s on our env / on a zero-cost env, same run",
            f"{_span(tr['ours_over_zero_cost_env'], fmt='.2f')} (latest {tr['latest_steps_per_s'][0]} / "
            f"{tr['latest_steps_per_s'][1]} steps/s)",
            f">= {tr['target']}",
            "train",
        ],
        [
            "sweep: Ray start / per-trial orchestration overhead",
            f"{_span(sw['ray_start_s'], ' s')} / {_span(sw['per_trial_overhead_s'], ' s')}",
            "",
            "sweep",
        ],
        [
            "sweep: 4 trials of ~9 s, 2 workers over 1",
            f"{sw['speedup_2_over_1']} end to end, {sw['speedup_without_start']} without the Ray start "
            f"(the machine's 2-process ceiling: {sw['ceiling']})",
            f">= {sw['target']}",
            "sweep",
        ],
        [
            "CLI cold start, `sweep --help`",
            f"{cli['help_s']} s (was {cli['help_s_before']} s)",
            f"<= {cli['target_s']} s",
            "cli",
        ],
        [
            "`sweep evaluate --controller pid2 --json` / `sweep report --format json` / `sweep status`",
            f"{cli['evaluate_pid2_s']} s / {cli['report_json_s']} s / {cli['status_s']} s",
            f"<= {cli['target_commands_s']} s",
            "cli",
        ],
        [
            "learned controllers (5 seeds, test queries): TD3; SAC; PPO; DDPG, median OK rise / offset / "
            "overshoot, training s per seed",
            "; ".join(f"{_ok(q[a])} in {q[a]['train_s_per_seed']} s" for a in algos),
            f">= {_ok(t)} in <= {t['train_s_per_seed']} s",
            "quality",
        ],
    ]
    cc = result("clean-clone")["result"]
    rows.append(
        ["`make test` on a clean clone, install included",
         f"{cc['total_min']} min ({cc['passed']} passed, {cc['skipped']} skipped, {cc['failed']} failed)",
         "<= 12 min", "clean-clone"]
    )  # fmt: skip
    if (EXPERIMENTS / "resume").exists():
        rs = result("resume")["result"]
        rows.append(
            ["resume states of the quickstart recipe's trial (TD3 64x64, 240k steps): their saves' share of "
             "the training time, the largest state",
             f"{rs['save_share_of_training_wall']:.1%} ({rs['resume_states']} saves, {rs['save_wall_s']} of "
             f"{rs['train_wall_s']} s); {rs['largest_state_mb']} MB", "<= 10%", "resume"]
        )  # fmt: skip
    body = [[w, m, g, f"[`{n}`](experiments/{n}/result.json)"] for w, m, g, n in rows]
    return _table(["what", "measured", "target", "source"], body, "").rstrip() + "\n"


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
    return _table(header, rows, _source("quickstart"))


def _spread(d: dict) -> str:
    return f"{d['median']:.2f} [{d['min']:.2f}, {d['max']:.2f}]"


NAMES = {"crossq": "CrossQ", "tqc": "TQC", "droq": "DroQ", "td3": "TD3", "sac": "SAC", "ddpg": "DDPG"}


MODERN = (
    "modern-algos",
    "modern-algos-fast",
    "modern-algos-long",
    "one-cpu-minute",
    "modern-algos-schedule",
    "td3-minute",
    "td3-minute-batch128",
    "td3-minute-192k",
    "td3-linear-penalty",
    "modern-algos-levers",
    "modern-algos-longer",
    "tqc-droq-longer",
    "tqc-droq-longest",
)


def modern_table() -> str:
    """``docs/recipes.md``: the algorithms since the paper beside TD3's and SAC's recipes,
    ``bench/quality.py`` on the grids of :data:`MODERN`:
    nominal, test queries, median [min, max] over seeds, the OK sum's IQM and 95% CI, the
    training CPU per seed, and whether the median reaches the paper's best rows."""
    import yaml

    rows = []
    for name in MODERN:
        r = result(name)["result"]
        grid = yaml.safe_load((EXPERIMENTS / name / "grid.yaml").read_text())
        for label, rec in r["recipes"].items():
            nominal = rec["nominal"]
            iqm, (lo, hi) = nominal["ok_sum"]["iqm"], nominal["ok_sum"]["iqm_ci"]
            algo = label.split()[0]
            budget = grid["total_steps"]
            steps = budget[algo] if isinstance(budget, dict) else budget
            hyper = (grid.get("hyperparams") or {}).get(algo, {})
            critic = "x".join(map(str, hyper.get("critic_layers", []))) or "64x64"
            calls, per_call = hyper.get("train_freq", 1), hyper.get("gradient_steps", 1)
            utd = per_call / calls
            grouped = f" ({per_call} every {calls})" if calls > 1 else ""
            lr = ", lr to 0" if grid.get("lr_schedule") == "linear" else ""
            penalty = float(re.search(r" overshoot ([\d.]+)", label).group(1))  # an axis, or the grid's
            shaped = f", penalty {penalty:g}" if penalty != 2.0 else ""
            if hyper.get("batch_size", 256) != 256:
                shaped += f", batch {hyper['batch_size']}"
            rows.append(
                [
                    f"{NAMES.get(algo, algo)}, critics {critic}, {steps // 1000}k steps, "
                    f"{utd:g} update{'' if utd == 1 else 's'} per step{grouped}{lr}{shaped} (`{name}`)",
                    _spread(nominal["rise"]),
                    _spread(nominal["offset"]),
                    _spread(nominal["overshoot"]),
                    f"{iqm:.1f} [{lo:.1f}, {hi:.1f}]",
                    f"{rec['train_cpu_s_median']:.0f} [max {rec['train_cpu_s_max']:.0f}]",
                    ("both" if rec["reaches_paper_best"] else "SAC's" if rec["reaches_paper_sac"] else "no"),
                ]
            )
    header = [
        "recipe",
        "OK rise",
        "OK offset",
        "OK overshoot",
        "OK sum IQM [95% CI]",
        "training CPU-s per seed",
        "median >= the paper's best rows",
    ]
    sources = " ".join(_source(n) for n in MODERN)
    return _table(header, rows, sources)


def train_cost_table() -> str:
    """``docs/recipes.md``: ``bench/train_cost.py``, TD3's recipes trained in full by turns,
    bound, two at once: their training CPU side by side in one run."""
    import yaml

    r = result("train-cost")["result"]
    rows = []
    for name, g in r["grids"].items():
        path, _, trial = name.partition(":")
        grid = yaml.safe_load((ROOT / path).read_text())
        hyper = (grid.get("hyperparams") or {}).get(r["algo"], {})
        calls, per_call = hyper.get("train_freq", 1), hyper.get("gradient_steps", 1)
        batch = hyper.get("batch_size", 256)
        rows.append(
            [
                f"`{path}`" + (f" (trial `{trial}`)" if trial else ""),
                f"{g['steps'] // 1000}k",
                f"{per_call} every {calls}",
                batch,
                f"{g['cpu_s']:.1f}",
                ", ".join(f"{c:.0f}" for c in g["cpu_s_runs"]),
                f"{g['cpu_over_first']:.3f}",
            ]
        )
    header = [
        f"{r['algo']} recipe, {r['concurrent']} at once, {r['repeats']} turns",
        "steps",
        "updates",
        "batch",
        "training CPU-s (median)",
        "each run",
        "over the first (median of turns)",
    ]
    return _table(header, rows, _source("train-cost"))


def update_cost_table() -> str:
    """``docs/benchmarks.md``: ``bench/update_cost.py``, one gradient step of each algorithm at
    its recipe's networks and batch, against the two rooflines measured in the same run."""
    r = result("update-cost")["result"]
    rows = []
    for algo, a in r["algos"].items():
        nets = f"{'x'.join(map(str, a['actor']))} / {a['n_critics']} x {'x'.join(map(str, a['critic']))}"
        rows.append(
            [
                algo,
                nets,
                a["batch"],
                a["policy_delay"],
                f"{a['ms_per_update']:.3f}",
                f"{a['env_step_ms']:.3f}",
                f"{a['updates_per_step']:g}",
                f"{a['training_step_ms']:.3f}",
                f"{a['mflop_per_update']:.1f}",
                f"{a['gflops']:.1f}",
                f"{100 * a['share_of_peak']:.0f}%",
                f"{a['gemm_floor_ms']:.3f}",
                f"{100 * a['share_of_floor']:.0f}%",
            ]
        )
    header = [
        "algo",
        "actor / critics",
        "batch",
        "policy delay",
        "ms per gradient step",
        "env step, ms",
        "updates per env step",
        "training step, ms",
        "MFLOP per step",
        "GFLOP/s",
        f"of peak ({r['peak_gflops']:.0f} GFLOP/s)",
        "GEMM floor, ms",
        "floor / step",
    ]
    return _table(header, rows, _source("update-cost"))


def cpu_binding_table() -> str:
    """``docs/bill.md``: ``bench/cpu_binding.py``, a trial's training bound to a CPU of its own
    and unbound, by turns, as many at once as a sweep runs here."""
    r = result("cpu-binding")["result"]
    rows = [
        [
            kind,
            f"{r[kind]['cpu_s']:.2f}",
            f"{r[kind]['wall_s']:.2f}",
            f"{r[kind]['threads']:g}",
        ]
        for kind in ("bound", "unbound")
    ]
    rows.append(
        [
            "unbound over bound (median of the pairs)",
            f"{r['unbound_over_bound_cpu_s']:.3f}",
            f"{r['unbound_over_bound_wall_s']:.3f}",
            "same parameters" if r["same_parameters"] else "parameters differ",
        ]
    )
    hyper = ", ".join(f"{k} {v}" for k, v in r["hyperparams"].items())
    header = [
        f"{r['algo']} of `{r['grid']}`{' (' + hyper + ')' if hyper else ''}, {r['steps']:,} steps, "
        f"{r['concurrent']} at once, {r['repeats']} turns",
        "training CPU-s",
        "training wall s",
        "threads",
    ]
    return _table(header, rows, _source("cpu-binding"))


CONDITION_NAMES = {"nominal": "nominal", "motor_failure": "motor failure (0.2)", "wind": "wind (3 m/s)"}


def _recipe_name(label: str) -> str:
    """A robust recipe's label without what every recipe of the grid shares (TD3, 64x64, the
    overshoot shaping, the hash): what it observes, trains under and on which episodes."""
    name = re.sub(r" \[[0-9a-f]+\]$", "", label).replace(" overshoot 2", "")
    name = name.replace(" measured relative", ", overshoot measured relative to the step")
    name = re.sub(r"^td3 (\d+x\d+) (\S+)", lambda m: m[2] if m[1] == "64x64" else f"{m[2]} ({m[1]})", name)
    name = re.sub(r"@([0-9.]+)-([0-9.]+)", r" drawn per episode from [\1, \2]", name)
    name = re.sub(r"@([0-9.]+)", r" at \1", name).replace("motor_failure", "motor failure")
    name = name.replace(" trained ", " trained under ").replace(" lr linear", ", lr falling to 0")
    return re.sub(r"flights (\d+)", r"on \1 s flights", name)


def _named(run: dict, label: str) -> str:
    """A robust recipe's name, with its budget where it is not the grid's."""
    steps = run["recipes"][label].get("total_steps", run.get("total_steps"))
    name = _recipe_name(label)
    return name if steps == run.get("total_steps") else f"{name}, {steps // 1000}k steps"


def _judged(cell: dict) -> str:
    """OK rise / offset / overshoot (OK sum), medians over seeds, with the sum's IQM and CI."""
    ok = [
        cell[k]["median"] if isinstance(cell[k], dict) else cell[k] for k in ("rise", "offset", "overshoot")
    ]
    total = cell["ok_sum"]
    if not isinstance(total, dict):
        return f"{_ok(ok)} ({total:.1f})"
    lo, hi = total["iqm_ci"]
    return f"{_ok(ok)} ({total['median']:.1f}; IQM {total['iqm']:.1f} [{lo:.1f}, {hi:.1f}])"


def _robust_grid_table(name: str) -> str:
    r = result(name)["result"]
    conditions = list(r["pid2"])
    rows = []
    for label, recipe in r["recipes"].items():
        cells = [_judged(recipe[c]) for c in conditions]
        rows.append([_named(r, label), *cells, f"{recipe['train_cpu_s_median']:.0f}"])
    rows.append(["PID2", *(_judged(r["pid2"][c]) for c in conditions), ""])
    rows.append(
        ["ceiling (best of every controller here)", *(_judged(r["ceiling"][c]) for c in conditions), ""]
    )
    header = ["recipe (observes, trained under, episodes)", *(CONDITION_NAMES.get(c, c) for c in conditions)]
    header.append("training CPU-s")
    what = f"{r['query_class']} test queries (seed {r['test_seed']}), allocation {r['allocation']}"
    return _table(header, rows, f"{what}; median of 5 seeds. " + _source(name))


def robust_vehicle_table() -> str:
    """``bench/robust.py --grid docs/experiments/robust-vehicle/grid.yaml``: every recipe under every
    condition."""
    return _robust_grid_table("robust-vehicle")


def robust_vehicle_medium_table() -> str:
    """The same checkpoints on medium test queries."""
    return _robust_grid_table("robust-vehicle-medium")


def robust_vehicle_shares_table() -> str:
    """Per recipe and training condition: the shares of steps at the physics' limits in its
    training episodes against its evaluation's, medians over seeds."""
    r = result("robust-vehicle")["result"]
    rows = []
    for label, recipe in r["recipes"].items():
        for cond, shares in recipe.get("training_vs_evaluation", {}).items():
            cells = [f"{v['training']:.1f} / {v['evaluation']:.1f}" for v in shares.values()]
            rows.append([_named(r, label), cond, *cells])
    header = ["recipe", "condition", "thrust at its cap, %", "motor 1 capped, %", "wind beyond authority, %"]
    return _table(header, rows, "Training episodes / evaluation episodes. " + _source("robust-vehicle"))


def trained_under_failure_table() -> str:
    """The paper's failure-trained rows beside this grid's failure-trained recipes and the
    nominal-trained ones, tested under motor failure and nominal (OK columns)."""
    published = json.loads((ROOT / "quadsweep" / "dashboards" / "published_tables.json").read_text())
    r = result("robust-vehicle")["result"]
    rows = []
    for table, cond in (("failnonnomnonnom", "motor_failure"), ("failnonnomnom", "nominal")):
        for row in published["tables"][table]:
            rows.append(
                [
                    CONDITION_NAMES[cond],
                    f"the paper's {row['controller'].upper()}, trained under failure",
                    _ok(row),
                ]
            )
        for label, recipe in r["recipes"].items():
            if label.startswith(
                ("td3 64x64 err3+failure ", "td3 64x64 err3+failure+thrust ")
            ) or _recipe_name(label) in ("err3", "err3 on 20 s flights"):
                rows.append([CONDITION_NAMES[cond], _named(r, label), _judged(recipe[cond])])
    header = ["tested under", "controller", "OK rise / offset / overshoot"]
    source = (
        "The paper's rows: `quadsweep/dashboards/published_tables.json` (`original` model, "
        "selected on its test queries). "
    )
    return _table(header, rows, source + _source("robust-vehicle"))


def robust_vehicle_curves_table() -> str:
    """Each recipe's training curve: the median validation OK sum every 60k steps."""
    r = result("robust-vehicle")["result"]
    steps = sorted({int(k) for recipe in r["recipes"].values() for k in recipe["validation_ok_sum"]})
    shown = [k for k in steps if k % 60_000 == 0]
    rows = [
        [_named(r, label), *(recipe["validation_ok_sum"].get(str(k), "") for k in shown)]
        for label, recipe in r["recipes"].items()
    ]
    header = ["recipe", *(f"{k // 1000}k steps" for k in shown)]
    note = "Validation queries (eval seed 0), OK sum averaged over the recipe's training conditions. "
    return _table(header, rows, note + _source("robust-vehicle"))


def robust_vehicle_envelope_table() -> str:
    """Per recipe and condition: its median OK sum over seeds beside the best of its own seeds
    per episode and axis (the ceiling's envelope, over those seeds alone)."""
    r = result("robust-vehicle")["result"]
    conditions = list(r["pid2"])
    rows = []
    for label, recipe in r["recipes"].items():
        envelope = recipe["seeds_ceiling_ok_sum"]
        cells = [f"{recipe[c]['ok_sum']['median']:.1f} / {envelope[c]:.1f}" for c in conditions]
        rows.append([_named(r, label), *cells])
    ceiling = [f"{r['ceiling'][c]['ok_sum']:.1f}" for c in conditions]
    rows.append(["ceiling (best of every controller here)", *ceiling])
    header = ["recipe", *(CONDITION_NAMES.get(c, c) for c in conditions)]
    note = "OK sum: median of 5 seeds / the best of those 5 per episode and axis. "
    return _table(header, rows, note + _source("robust-vehicle"))


def robust_vehicle_in_range_table() -> str:
    """Under motor failure: every recipe and PID2 on the plain mixer, with the desaturating
    shift clipped to the action's range, and with the desaturating mixer."""
    runs = {
        "plain mixer": result("robust-vehicle")["result"],
        "the shift within the action's range": result("robust-vehicle-in-range")["result"],
        "`allocation: desaturate`": result("robust-vehicle-desaturate")["result"],
    }
    labels = list(runs["plain mixer"]["recipes"])
    rows = [
        [
            _named(runs["plain mixer"], label),
            *(_judged(run["recipes"][label]["motor_failure"]) for run in runs.values()),
        ]
        for label in labels
    ]
    rows.append(["PID2", *(_judged(run["pid2"]["motor_failure"]) for run in runs.values())])
    sources = " ".join(_source(n) for n in ("robust-vehicle-in-range", "robust-vehicle-desaturate"))
    return _table(["under motor failure (0.2)", *runs], rows, sources)


def robust_vehicle_command_gain_table() -> str:
    """``bench/command_gain.py``: per recipe, the gain chosen on validation queries, the medium
    test queries nominal at the gain 1 and at it, and what it costs on easy test queries."""
    r = result("robust-vehicle-command-gain")["result"]
    names = result("robust-vehicle")["result"]  # the same recipes, with their budgets
    rows = []
    for label, recipe in r["recipes"].items():
        gain = recipe["chosen_gain"]
        plain, slow = recipe["gain 1"], recipe[f"gain {gain:g}"]
        validation = [recipe["validation"][str(float(g))]["overshoot"] for g in (1, gain)]
        easy = [
            f"{plain['easy'][c]['ok_sum']['median']:.1f} / {slow['easy'][c]['ok_sum']['median']:.1f}"
            for c in plain["easy"]
        ]
        rows.append(
            [
                _named(names, label),
                f"{gain:g}",
                f"{validation[0]:.2f} / {validation[1]:.2f}",
                _judged(plain["medium"]["nominal"]),
                _judged(slow["medium"]["nominal"]),
                *easy,
            ]
        )
    pid2 = r["pid2"]
    conditions = list(pid2["easy"])
    rows.append(
        [
            "PID2",
            "",
            f"{r['pid2_validation']['overshoot']:.2f}",
            _judged(pid2["medium"]["nominal"]),
            "",
            *(f"{pid2['easy'][c]['ok_sum']:.1f}" for c in conditions),
        ]
    )
    header = [
        "recipe",
        "gain",
        "validation, medium, nominal: OK overshoot at 1 / at the gain",
        "medium test queries, nominal, gain 1",
        "the same at the gain",
        *(f"easy, {CONDITION_NAMES.get(c, c)}: OK sum at 1 / at the gain" for c in conditions),
    ]
    note = (
        f"Gain: {r['selection']}, of {', '.join(f'{g:g}' for g in r['gains'])}. Test queries seed "
        f"{r['test_seed']}; medians of 5 seeds. "
    )
    return _table(header, rows, note + _source("robust-vehicle-command-gain"))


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
            f"{_slashed(r['closed_loop_ok_python'])}; {_slashed(r['closed_loop_ok_c'])}",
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
    return _table(["what", "measured"], rows, _source("firmware"))


def _brackets() -> list[dict]:
    """Every finished bracket of the study (``docs/study/*.bracket.json``, ``bench/bracket.py``)."""
    return [json.loads(p.read_text()) for p in sorted((ROOT / "docs" / "study").glob("*.bracket.json"))]


def _brackets_source(kept: list[dict]) -> str:
    beside = "; ".join(f"{b['bracket']}: {b['beside']}" for b in kept)
    return (
        f"Source: `docs/study/*.bracket.json`; `python -m bench.bracket OUT --time TIME`. Beside: {beside}."
    )


def study_brackets_table() -> str:
    """``docs/paper.md``: each finished bracket's trials and bill, and its record's size."""
    kept, rows = _brackets(), []
    for b in kept:
        r = b["result"]
        states = ", ".join(f"{n} {state}" for state, n in sorted(r["by_status"].items()))
        record = ROOT / "docs" / "study" / f"{b['bracket']}.record.zip"
        rows.append(
            [
                f"`{b['bracket']}`",
                f"{r['trials']} ({states})",
                f"{r['train_cpu_s']:,.0f}",
                f"{r['eval_s']:,.0f}",
                f"{r['driver_cpu_s']:,.0f}",
                f"{r['wall_s']:,.0f}",
                f"{r['asha_share_measured']:.3f}",
                f"{record.stat().st_size / 1e6:.2f}" if record.exists() else "-",
            ]
        )
    header = [
        "bracket",
        "trials",
        "train CPU-s",
        "eval s",
        "driver CPU-s",
        "wall s",
        "ASHA share",
        "record MB",
    ]
    return _table(header, rows, _brackets_source(kept))


def study_scale_table() -> str:
    """``docs/benchmarks.md``: the store at the study's real scale, per finished bracket."""
    kept, rows = _brackets(), []
    for b in kept:
        r = b["result"]
        rows.append(
            [
                f"`{b['bracket']}`",
                r["trials"],
                f"{r['duckdb_mb']:.1f} / {r['parquet_mb']:.1f}",
                f"{1000 * r['ingest_s_first20_median']:.0f} / {1000 * r['ingest_s_last20_median']:.0f}",
                f"{r['driver_rss_mb_max']:,.0f}",
                f"{r['disk_per_trial_mb_median']:.2f} / {r['disk_per_trial_mb_max']:.1f}",
            ]
        )
    header = [
        "bracket",
        "trials",
        "DuckDB / Parquet MB",
        "ingest ms, first 20 / last 20 (median)",
        "driver peak MB",
        "disk per trial MB, median / max",
    ]
    return _table(header, rows, _brackets_source(kept))


TABLES: dict[str, Callable[[], str]] = {
    "modern": modern_table,
    "update-cost": update_cost_table,
    "train-cost": train_cost_table,
    "cpu-binding": cpu_binding_table,
    "benchmarks": benchmarks_table,
    "quickstart": quickstart_table,
    "verify": verify_table,
    "readme": readme_table,
    "robust": robust_table,
    "robust-vehicle": robust_vehicle_table,
    "robust-vehicle-medium": robust_vehicle_medium_table,
    "robust-vehicle-shares": robust_vehicle_shares_table,
    "trained-under-failure": trained_under_failure_table,
    "robust-vehicle-curves": robust_vehicle_curves_table,
    "robust-vehicle-in-range": robust_vehicle_in_range_table,
    "robust-vehicle-envelope": robust_vehicle_envelope_table,
    "robust-vehicle-command-gain": robust_vehicle_command_gain_table,
    "firmware": firmware_table,
    "study-brackets": study_brackets_table,
    "study-scale": study_scale_table,
}


def render(text: str) -> str:
    def fill(m: re.Match) -> str:
        table = TABLES[m.group("id")]
        return m.group(1) + table() + m.group(4)

    return BLOCK.sub(fill, text)


def main() -> None:
    check = "--check" in sys.argv[1:]
    stale = []
    for page in PAGES:
        text = page.read_text()
        new = render(text)
        if new != text:
            stale.append(page.relative_to(ROOT))
            if not check:
                page.write_text(new)
    if check and stale:
        sys.exit(f"stale tables in {', '.join(map(str, stale))}: run `make docs`")
    for page in stale if not check else []:
        print(f"rendered {page}")


if __name__ == "__main__":
    main()
