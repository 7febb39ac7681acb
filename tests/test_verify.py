"""``sweep verify`` (``quadsweep.verify``): the enclosure holds every simulated trajectory of
a box (PID1, PID2 and a small network, nominal and under motor failure), a point box
encloses its one trajectory within a few ulps, the bounds are below every sampled margin
and below falsification's worst, removing the rounding or a non-smooth enclosure lets a
constructed case escape, each transfer function holds its concrete counterpart and
python-flint's arb balls, and bad input is one line."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from quadsweep.cli.app import app
from quadsweep.errors import InputError
from quadsweep.pipeline.box import AXES, parse_box
from quadsweep.pipeline.checkpoint import MlpActor
from quadsweep.stl.observers import CLAUSES
from quadsweep.verify import affine as A
from quadsweep.verify.affine import Affine, Symbols
from quadsweep.verify.closed_loop import NetworkLoop, Ops, enclose
from quadsweep.verify.margins import clause_bounds
from quadsweep.verify.verify import Target, escapes, falsify_box, sampled_margins, simulate, target_of

runner = CliRunner()
SMALL_STATE = {
    "z": [0.49, 0.51],
    "u": [-0.02, 0.02],
    "v": [-0.02, 0.02],
    "w": [-0.02, 0.02],
    "phi": [-0.01, 0.01],
    "theta": [-0.01, 0.01],
    "psi": [-0.02, 0.02],
    "p": [-0.005, 0.005],
    "q": [-0.005, 0.005],
    "r": [-0.005, 0.005],
}


def small_box(condition="nominal", **query):
    return parse_box(
        {
            "initial_state": SMALL_STATE,
            "query": query or {"p": 0.2},
            "plateau_start": 0.03,
            "condition": condition,
        }
    )


def small_network(obs_dim: int = 3, seed: int = 0) -> MlpActor:
    """A random 8x8 ReLU actor (what matters here is its arithmetic, not its quality)."""
    rng = np.random.default_rng(seed)
    shapes = [(obs_dim, 8), (8, 8), (8, 3)]
    ws = tuple((rng.normal(size=s) * 0.5).astype(np.float32) for s in shapes)
    bs = tuple((rng.normal(size=s[1]) * 0.1).astype(np.float32) for s in shapes)
    return MlpActor(ws, bs, "relu", "tanh")


def network_target(actor: MlpActor, obs: str = "err3", condition: str = "nominal") -> Target:
    from quadsweep.env.policy import PolicyController

    return Target(
        "net",
        lambda sym, ops: NetworkLoop(actor, obs, condition, sym, ops),
        lambda: PolicyController(actor, obs, condition),
    )


def pid_target(name: str) -> Target:
    return target_of(name, None, None, None)[0]


CASES = [
    ("pid1", "nominal"),
    ("pid2", "nominal"),
    ("net", "nominal"),
    ("pid2", {"motor_failure": [0.1, 0.2]}),
    ("net", {"motor_failure": [0.1, 0.2]}),
]


@pytest.mark.parametrize(("controller", "condition"), CASES)
def test_every_simulated_trajectory_lies_inside_the_tube(controller, condition):
    box = small_box(condition, p=0.2, q=-0.1)
    target = network_target(small_network()) if controller == "net" else pid_target(controller)
    enc = enclose(target.make_loop, box)
    trace = simulate(target, box, box.sample(10000))  # 10,000 and every corner
    assert escapes(enc, trace) == 0
    # every bound is below every sampled margin of its clause
    sampled = sampled_margins(trace)
    for b in clause_bounds(enc, box):
        assert b.lower <= sampled[:, AXES.index(b.axis), CLAUSES.index(b.clause)].min()


def test_the_bounds_are_below_falsifications_worst():
    box = small_box(p=0.2)
    target = pid_target("pid2")
    bounds = {f"{b.axis}.{b.clause}": b.lower for b in clause_bounds(enclose(target.make_loop, box), box)}
    found = falsify_box(target, box, budget=200)
    assert bounds.keys() == found.keys()
    assert all(bounds[k] <= found[k] for k in bounds)


def _point_box_tube(controller: str):
    point = {k: (lo + hi) / 2 for k, (lo, hi) in SMALL_STATE.items()}
    box = parse_box({"initial_state": point, "query": {"p": 0.2}, "plateau_start": 0.03})
    target = network_target(small_network()) if controller == "net" else pid_target(controller)
    enc = enclose(target.make_loop, box)
    trace = simulate(target, box, np.full((1, 14), 0.5))
    assert escapes(enc, trace) == 0
    rates = trace.state[0, : len(enc.t), 7:10]
    widths = (enc.hi - enc.lo)[:, 7:10]
    assert np.all((enc.lo[:, 7:10] <= rates) & (rates <= enc.hi[:, 7:10]))
    return widths, np.spacing(np.maximum(np.abs(rates), 1.0))


@pytest.mark.parametrize("controller", ["pid1", "pid2"])
def test_a_point_box_encloses_its_one_trajectory_within_a_few_ulps(controller):
    widths, ulp = _point_box_tube(controller)
    assert np.all(widths <= 1e6 * ulp)  # within a millionth of a rad/s over the whole horizon


def test_a_point_box_of_a_float32_network_is_as_wide_as_its_rounding():
    """A float32 network's command carries its sgemm's rounding bound (a few float32 ulps,
    about 1e-2 PWM): float64-tight until a command's enclosure straddles a PWM rounding
    boundary, then one PWM unit of ambiguity, which the tube keeps, and no more."""
    widths, ulp = _point_box_tube("net")
    assert np.all(widths[:20] <= 1e6 * ulp[:20])
    assert np.all(widths <= 1e-2)


def test_an_enclosure_leaves_the_process_rounding_to_nearest():
    """Interval libraries that switch the FPU to upward rounding and leave it there would
    make every later simulation in the process round up; ours never touches the mode."""
    import ctypes
    import ctypes.util

    libm = ctypes.CDLL(ctypes.util.find_library("m"))
    to_nearest = libm.fegetround()
    enclose(pid_target("pid2").make_loop, small_box(p=0.2))
    assert libm.fegetround() == to_nearest
    assert round(0.03, 10) == 0.03


# --- mutation: containment catches an unsound enclosure ---


def test_without_outward_rounding_a_float32_layer_escapes(monkeypatch):
    """A point input, so that nothing but rounding separates the enclosure from numpy's
    float32 result: removing the rounding terms makes the enclosure miss it."""
    actor = small_network(3, seed=4)
    x = np.array([0.1234567, -0.7654321, 0.3333333], dtype=np.float32)
    concrete = (x @ actor.weights[0] + actor.biases[0]).astype(np.float64)
    sym = Symbols(16)

    def enclosed():
        return A.dense32([Affine(sym, float(v)) for v in x], actor.weights[0], actor.biases[0])

    assert all(out.interval().contains(c) for out, c in zip(enclosed(), concrete, strict=True))
    monkeypatch.setattr(A, "U32", 0.0)
    monkeypatch.setattr(A, "U64", 0.0)
    monkeypatch.setattr(A, "TINY", 0.0)
    monkeypatch.setattr(A, "INFLATE", 1.0)
    assert not all(out.interval().contains(c) for out, c in zip(enclosed(), concrete, strict=True))


def test_without_the_rint_enclosure_the_trajectories_escape():
    box = small_box(p=0.2)
    target = pid_target("pid2")
    trace = simulate(target, box, box.sample(500))
    assert escapes(enclose(target.make_loop, box), trace) == 0
    unsound = Ops(rint=lambda a: a.copy())  # PWM rounding "removed"
    assert escapes(enclose(target.make_loop, box, unsound), trace) > 0


def one_sided_network(gain: float = 2.0, weight: float = 0.5) -> MlpActor:
    """Each axis's command ``tanh(weight relu(gain error))``: it corrects one sign of the
    error only, so where the error straddles 0 the ReLU's clipping is the whole story."""
    hidden = np.eye(3, dtype=np.float32) * np.float32(gain)
    out = np.eye(3, dtype=np.float32) * np.float32(weight)
    zeros = np.zeros(3, np.float32)
    return MlpActor((hidden, out), (zeros, zeros), "relu", "tanh")


def test_without_the_relu_enclosure_the_trajectories_escape():
    box = small_box(p=0.2)  # the initial rates straddle the query 0: so do the errors
    target = network_target(one_sided_network())
    trace = simulate(target, box, box.sample(500))
    assert escapes(enclose(target.make_loop, box), trace) == 0
    # a ReLU that keeps its input where it straddles 0 (the linear part alone)
    unsound = Ops(relu=lambda a: a.copy() if a.interval().hi > 0 else Affine(a.sym, 0.0))
    assert escapes(enclose(target.make_loop, box, unsound), trace) > 0


# --- each transfer function: its concrete counterpart on points, arb balls on intervals ---

finite = st.floats(-2.0, 2.0, allow_nan=False)
widths = st.floats(0.0, 0.3, allow_nan=False)


def _form(sym, lo, hi):
    return Affine.of_interval(sym, lo, hi)


@settings(max_examples=60, deadline=None)
@given(
    c=finite,
    w=widths,
    d=finite,
    k=st.sampled_from(["sin", "cos", "square", "tanh32", "reciprocal", "relu", "rint", "clip"]),
)
def test_each_transfer_function_holds_its_concrete_counterpart_and_the_arb_ball(c, w, d, k):
    import flint

    lo, hi = c - w, c + w
    if k == "reciprocal" and lo <= 0.05:
        lo, hi = abs(lo) + 0.05, abs(lo) + 0.05 + 2 * w
    if k == "rint":
        lo, hi = 1000 * lo, 1000 * hi
    sym = Symbols(8)
    a = _form(sym, lo, hi)
    ops = {
        "sin": (A.sin, math.sin, lambda b: b.sin()),
        "cos": (A.cos, math.cos, lambda b: b.cos()),
        "square": (A.square, lambda x: x * x, lambda b: b * b),
        "tanh32": (A.tanh32, lambda x: float(np.tanh(np.float32(x))), lambda b: b.tanh()),
        "reciprocal": (A.reciprocal, lambda x: 1.0 / x, lambda b: 1 / b),
        "relu": (A.relu, lambda x: max(x, 0.0), lambda b: b if b > 0 else flint.arb(0)),
        "rint": (A.rint, lambda x: float(np.rint(x)), None),
        "clip": (lambda v: A.clip(v, -0.5, 0.5), lambda x: min(max(x, -0.5), 0.5), None),
    }
    enclosed, concrete, ball = ops[k]
    out = enclosed(a).interval()
    t = 0.5 + 0.5 * math.tanh(d)  # a point of the input interval
    x = lo + (hi - lo) * t
    if k == "tanh32":
        x = float(np.float32(x))
        if not lo <= x <= hi:
            return
    assert out.lo <= concrete(x) <= out.hi
    if ball is not None and k != "relu":
        exact = ball(flint.arb(x))
        assert out.lo <= float(exact.lower()) and float(exact.upper()) <= out.hi


@settings(max_examples=30, deadline=None)
@given(xs=st.lists(finite, min_size=3, max_size=3), seed=st.integers(0, 1000))
def test_a_float32_layer_holds_numpys_sgemm_and_the_exact_sum(xs, seed):
    import flint

    actor = small_network(3, seed=seed)
    x = np.array(xs, dtype=np.float32)
    sym = Symbols(8)
    outs = A.dense32([Affine(sym, float(v)) for v in x], actor.weights[0], actor.biases[0])
    concrete = x @ actor.weights[0] + actor.biases[0]
    for j, out in enumerate(outs):
        box = out.interval()
        assert box.lo <= float(concrete[j]) <= box.hi
        exact = sum(
            (flint.arb(float(x[i])) * flint.arb(float(actor.weights[0][i, j])) for i in range(3)),
            flint.arb(0),
        )
        exact += flint.arb(float(actor.biases[0][j]))
        assert box.lo <= float(exact.lower()) and float(exact.upper()) <= box.hi


def test_one_rk4_step_holds_the_kernels_step():
    from quadsweep.env.kernels import rk4_step as kernel_step
    from quadsweep.env.params import get_preset, pack
    from quadsweep.verify.closed_loop import rk4_step

    P = pack(get_preset("paper").params)
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = rng.uniform(-0.3, 0.3, 10)
        wrench = np.concatenate([[0, 0], rng.uniform(0.2, 0.4, 1), rng.uniform(-1e-4, 1e-4, 3)])
        concrete = x.copy()
        kernel_step(concrete, np.zeros(4), wrench, False, 0.0, 0.0, 0.0, P, 0.01, np.empty((7, 10)))
        sym = Symbols(32)
        out = rk4_step([Affine(sym, v) for v in x], [Affine(sym, v) for v in wrench], P, 0.01)
        assert all(o.interval().contains(c) for o, c in zip(out, concrete, strict=True))


# --- bad input: one line, nothing runs ---


@pytest.mark.parametrize(
    ("box", "field"),
    [
        ({"initial_state": {"p": [0.1, -0.1]}, "query": {"p": 0.2}}, "initial_state.p"),
        ({"initial_state": {"spin": [0, 1]}, "query": {"p": 0.2}}, "initial_state.spin"),
        ({"query": {"p": 0.9}}, "query.p"),
        ({"query": {"p": 0.02}}, "query.p"),
        ({"query": {"p": 0.2}, "plateau_start": 0.04}, "plateau_start"),
        ({"query": {"p": 0.2}, "condition": {"wind": 3}}, "condition"),
        ({"query": {}}, "query"),
    ],
)
def test_a_bad_box_is_one_line_naming_its_field(tmp_path, box, field):
    path = tmp_path / "box.json"
    path.write_text(json.dumps(box))
    result = runner.invoke(app, ["verify", "--controller", "pid2", "--box", str(path)])
    assert result.exit_code == 2 and result.output.count("\n") == 1, result.output
    assert result.output.startswith(f"error: {field}")


def test_a_network_of_an_unsupported_observation_set_is_refused(tmp_path):
    actor = small_network(4)
    with pytest.raises(InputError, match="obs: 'err3\\+wind'"):
        NetworkLoop(actor, "err3+wind", "nominal", Symbols(8), Ops())


def test_the_cli_prints_bounds_and_writes_the_tube(tmp_path):
    path = tmp_path / "box.json"
    path.write_text(json.dumps({"initial_state": SMALL_STATE, "query": {"p": 0.2}, "plateau_start": 0.03}))
    out = tmp_path / "out"
    result = runner.invoke(
        app,
        [
            "verify",
            "--controller",
            "pid2",
            "--box",
            str(path),
            "--json",
            "--samples",
            "200",
            "--out",
            str(out),
            "--falsify",
            "50",
        ],
    )
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert set(data["clauses"]) == {"p.overshoot", "p.offset", "p.rising"}
    for clause in data["clauses"].values():
        assert clause["verdict"] == ("verified" if clause["lower"] > 0 else "unknown")
        assert clause["lower"] <= clause["falsify_worst"]
    assert data["escaped_samples"] == 0 and data["seconds"] > 0
    assert (out / "tube.parquet").exists() and (out / "tube.png").exists()


def test_falsify_in_a_box_replays_and_lies_above_the_bound(tmp_path):
    """``sweep falsify --box``: its worst case replays through ``sweep evaluate
    --query-file`` to the same margin, and no clause's margin is below verify's bound."""
    import subprocess
    import sys

    path = tmp_path / "box.json"
    path.write_text(json.dumps({"initial_state": SMALL_STATE, "query": {"p": 0.2}, "plateau_start": 0.03}))
    sweep = [sys.executable, "-m", "quadsweep"]
    run = subprocess.run(
        [*sweep, "falsify", "--controller", "pid2", "--box", str(path), "--budget", "60",
         "--out", str(tmp_path / "f"), "--json"],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    found = json.loads(run.stdout)
    assert found["box"]["query"]["p"] == [0.2, 0.2] and found["tried"] == 60
    again = subprocess.run(
        [*sweep, "evaluate", "--controller", "pid2", "--query-file", str(tmp_path / "f" / "worst_case.json"),
         "--json"],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert abs(json.loads(again.stdout)["robustness"] - found["robustness"]) <= 1e-9
    bounds = clause_bounds(enclose(pid_target("pid2").make_loop, parse_box(json.loads(path.read_text()))),
                           parse_box(json.loads(path.read_text())))  # fmt: skip
    for b in bounds:
        assert b.lower <= found["margins"][b.axis][b.clause]


NETWORK = "examples/controllers/td3-64x64-err3.zip"  # a paper-level TD3 (bench/verify.py)


def test_a_lost_enclosure_bounds_nothing_and_the_split_cuts_the_rates_first():
    from pathlib import Path

    from quadsweep.pipeline.box import load_box
    from quadsweep.verify.verify import _spread, verify

    root = Path(__file__).resolve().parent.parent
    target, preset = target_of(str(root / NETWORK), None, None, None)
    box = load_box(root / "examples" / "boxes" / "roll-step.json", preset)
    whole = verify(target, box)  # this network's enclosure of the goals' box is lost
    assert whole.enclosure is None and all(v == -math.inf for v in whole.bounds.values())
    assert all(s == 0.0 for s in whole.verified_share.values())
    spread = _spread(target, box)
    names = [n for n, _, _ in box.coordinates()]
    assert names[int(np.argmax(spread))] in ("p", "q", "r")  # the initial rates spread it most
    result = runner.invoke(app, ["verify", "--controller", str(root / NETWORK), "--box",
                                 str(root / "examples" / "boxes" / "roll-step.json"), "--json",
                                 "--samples", "10"])  # fmt: skip
    assert result.exit_code == 0, result.output
    clauses = json.loads(result.output)["clauses"]
    assert all(c["lower"] is None and c["verdict"] == "unknown" for c in clauses.values())


def test_the_horizon_option_lengthens_the_enclosure():
    from pathlib import Path

    from quadsweep.pipeline.box import load_box
    from quadsweep.verify.verify import verify

    box_path = Path(__file__).resolve().parent.parent / "examples" / "boxes" / "roll-step.json"
    target, preset = target_of("pid2", None, None, None)
    box = load_box(box_path, preset)
    longer = verify(target, box._replace(horizon_s=1.0)).enclosure
    assert longer.t[-1] >= 1.0 - 0.011 > verify(target, box).enclosure.t[-1]
    result = runner.invoke(app, ["verify", "--controller", "pid2", "--box", str(box_path), "--horizon", "1.0",
                                 "--samples", "10", "--json"])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert json.loads(result.output)["box"]["horizon_s"] == 1.0
