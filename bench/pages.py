"""The tables that summarise many experiments on one page: the README's headline figures and
``docs/benchmarks.md``'s fast benchmarks, each row naming the experiment that holds its figures."""

from __future__ import annotations

from bench.tables import EXPERIMENTS, md_table, ok3, ratios, result, slashed, span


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
            f"{ok3(q['test']['network'])} (PID2 {ok3(q['test']['pid2'])}), in {q['wall_s']:.0f} s",
            "quickstart",
        ],
        [
            "learned controllers, median of 5 seeds, test queries: TD3; SAC",
            f"{ok3(qual['td3'])}; {ok3(qual['sac'])} (the paper's best, SAC: "
            f"{ok3(qual['paper_best_sac'])}), {qual['td3']['train_s_per_seed']} and "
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
            "under motor failure (0.2), OK sum of the nominal-trained recipe (trained on the plain "
            "mixer) / PID2: flown on the plain mixer against flown with `allocation: desaturate`",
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
            f"TD3 {slashed(u['td3']['ok_sum'])} in {slashed(u['td3']['train_cpu_s'])} s; "
            f"SAC {slashed(u['sac']['ok_sum'])} in {slashed(u['sac']['train_cpu_s'])} s",
            "utd",
        ],
        [
            "the whole study (`grids/paper-fast.yaml`) projected from a 1/8 sample, CPU-hours "
            "([the bill](docs/bill.md))",
            f"**{st['projected_cpu_h']} [95%: {st['projected_cpu_h_ci95'][0]}, "
            f"{st['projected_cpu_h_ci95'][1]}]** (raw {st['raw_cpu_h']}), against the paper's "
            f"{st['paper_cpu_h']:,}; its best, {st['best']['trial']}: {ok3(st['best'])}",
            "study-sample",
        ],
        [
            "TD3 at 16 updates every 32 steps, batch 128, median of 5 seeds, test queries "
            "([the recipes](docs/recipes.md#the-algorithms-since-the-paper))",
            f"{ok3([minute['nominal'][c]['median'] for c in ('rise', 'offset', 'overshoot')])} in "
            f"{minute['train_cpu_s_median']:.0f} CPU-s of training per seed (trials bound to a CPU "
            f"each){reached}",
            "td3-minute-batch128",
        ],
        [
            "training steps per CPU-second, quadsweep's SBX policies over SBX's own",
            ratios(result("sbx-step")["result"]["ours_over_sbx"]),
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
    return md_table(["what", "measured", "source"], body, "").rstrip() + "\n"


def benchmarks_table() -> str:
    """``docs/benchmarks.md``'s table: the fast benchmarks, with their targets."""
    env, stl, ev = result("env")["result"], result("stl")["result"], result("evaluate")["result"]
    tr, sw, cli = result("train")["result"], result("sweep")["result"], result("cli")["result"]
    q = result("quality")["result"]
    algos = ("td3", "sac", "ppo", "ddpg")
    t = q["target"]
    rows = [
        ["one gymnasium `step()`", span(env["step_us"], " µs"), f"<= {env['target_step_us']} µs", "env"],
        [
            "the same under `wind` / nominal, same run",
            span(env["wind_over_nominal_step"]),
            f"<= {env['target_ratio']}",
            "env",
        ],
        [
            "100 x 20 s PID2 rollout (compiled)",
            f"{span(env['rollout_100x20s_s'], ' s')} (the original: {env['original_s']} s)",
            f"<= {env['target_rollout_s']} s",
            "env",
        ],
        [
            "the same under `wind` / nominal, interleaved",
            span(env["wind_over_nominal_rollout"]),
            f"<= {env['target_ratio']}",
            "env",
        ],
        ["reference / compiled rollout, same 10 episodes", span(env["reference_over_compiled"]), "", "env"],
        [
            "observers, 300 (episode, axis) x 2000 samples",
            f"{span(stl['observers_ms'], ' ms')} (latest best {stl['latest_best_ms']} ms; the original: "
            f"{stl['original_s']} s)",
            f"<= {stl['target_ms']} ms",
            "stl",
        ],
        [
            "the same G/F work: RTAMT / ours",
            f"{span(stl['rtamt_over_ours'])} (latest {stl['latest_rtamt_over_ours']})",
            f">= {stl['target_rtamt']}",
            "stl",
        ],
        [
            "reference / fast evaluator, 1 x 400 samples",
            f"{span(stl['reference_over_fast'], fmt=',')} (latest {stl['latest_reference_over_fast']:,})",
            "",
            "stl",
        ],
        ["time per sample, windows 10x longer / normal", f"{stl['windows_10x_per_sample']}", "flat", "stl"],
        [
            "one checkpoint's evaluation, 64x64x64x64 SAC, 100 queries",
            f"{span(ev['seconds'], ' s', '.2f')} (inference {ev['inference_s']} s, simulation "
            f"{ev['simulation_s']} s, STL {ev['stl_s']} s)",
            f"<= {ev['target_s']} s",
            "evaluate",
        ],
        [
            "SAC steps/s on our env / on a zero-cost env, same run",
            f"{span(tr['ours_over_zero_cost_env'], fmt='.2f')} (latest {tr['latest_steps_per_s'][0]} / "
            f"{tr['latest_steps_per_s'][1]} steps/s)",
            f">= {tr['target']}",
            "train",
        ],
        [
            "sweep: Ray start / per-trial orchestration overhead",
            f"{span(sw['ray_start_s'], ' s')} / {span(sw['per_trial_overhead_s'], ' s')}",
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
            "; ".join(f"{ok3(q[a])} in {q[a]['train_s_per_seed']} s" for a in algos),
            f">= {ok3(t)} in <= {t['train_s_per_seed']} s",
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
    return md_table(["what", "measured", "target", "source"], body, "").rstrip() + "\n"


TABLES = {
    "readme": readme_table,
    "benchmarks": benchmarks_table,
}
