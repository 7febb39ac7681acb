"""HiPlot views of the experiment database: one row per (trial, checkpoint, test
condition), the trial's parameters then the metrics, coloured by the STL score.

The dashboard server registers a single fetcher, for this database's URI: any other URI
(a file path, ``../``, a URL) gets an error, never a file's contents; HiPlot's built-in
fetchers (CSV paths, URLs, demos) are not registered. The database is opened read-only
for each request, so it works while a sweep is still writing.
"""

from __future__ import annotations

import json
from pathlib import Path
from urllib.parse import quote

import hiplot as hip
from hiplot.experiment import ExperimentFetcherDoesntApply

from quadsweep.store import schema as S
from quadsweep.store.database import open_readonly

PARAMETERS = (
    "algo",
    "layers",
    "n_layers",
    "width",
    "obs",
    "train_condition",
    "train_severity",
    "model",
    "seed",
    "status",  # of the trial: a running trial's checkpoints are live
    "checkpoint_step",
    "test_condition",
    S.SEVERITY,
)
MEASURES = (*S.METRICS, S.STL_SCORE, S.CHATTER, S.MEAN_REWARD, *S.PER_AXIS_METRICS)
COLUMNS = (*PARAMETERS, *MEASURES)
URI_PREFIX = "quadsweep:"


def experiment_uri(out: Path) -> str:
    return URI_PREFIX + Path(out).resolve().name


def dashboard_url(host: str, port: int, out: Path) -> str:
    """The page with the experiment preselected (HiPlot's URL state is JSON-encoded)."""
    return f"http://{host}:{port}/?hip.load_uri={quote(json.dumps(experiment_uri(out)))}"


def dashboard_rows(out: Path) -> tuple[list[dict], list[str]]:
    """One row per evaluation with its trial's parameters, and the ``hp.<name>`` columns of
    the trials' hyperparameters (given or searched), pivoted from the hyperparams table."""
    con = open_readonly(out)
    try:
        cols = ", ".join(f"t.{c}" if c in S.TRIALS and c not in S.EVALUATIONS else f"e.{c}" for c in COLUMNS)
        rel = con.execute(
            f"SELECT e.trial_id, {cols} FROM evaluations e JOIN trials t USING (trial_id) "
            "ORDER BY t.algo, t.layers, e.checkpoint_step, e.test_condition"
        )
        names = ["trial_id", *COLUMNS]
        rows = [dict(zip(names, r, strict=True)) for r in rel.fetchall()]
        hyper: dict[str, dict[str, object]] = {}
        for trial_id, name, value, text in con.execute(
            "SELECT trial_id, name, value, text FROM hyperparams"
        ).fetchall():
            hyper.setdefault(trial_id, {})[f"hp.{name}"] = text if value is None else value
    finally:
        con.close()
    hp_columns = sorted({k for h in hyper.values() for k in h})
    for row in rows:
        row.update({k: hyper.get(row["trial_id"], {}).get(k) for k in hp_columns})
    return rows, hp_columns


def build_experiment(out: Path) -> hip.Experiment:
    exp = hip.Experiment()
    rows, hp_columns = dashboard_rows(out)
    columns = (*PARAMETERS, *hp_columns, *MEASURES)
    for row in rows:
        uid = f"{row['trial_id']}/{row['checkpoint_step']}/{row['test_condition']}@{row[S.SEVERITY]:g}"
        values = {k: ("" if row[k] is None else row[k]) for k in columns}
        values["layers"] = values["layers"] or "-"
        exp.datapoints.append(hip.Datapoint(uid=uid, values=values))
    exp.colorby = S.STL_SCORE
    # HiPlot draws the parallel plot's order right to left: parameters end up on the left.
    exp.display_data(hip.Displays.PARALLEL_PLOT).update({"order": list(reversed(columns)), "hide": ["uid"]})
    exp.display_data(hip.Displays.TABLE).update({"order": ["uid", *columns]})
    return exp


def fetcher_for(out: Path):
    """The only fetcher of the dashboard: exactly this database's URI."""
    uri = experiment_uri(out)

    def fetch(requested: str) -> hip.Experiment:
        if requested != uri:
            raise ExperimentFetcherDoesntApply(requested)
        return build_experiment(out)

    return fetch


def create_app(out: str | Path):
    """A Flask app serving HiPlot's page and ``/data`` for this database only."""
    from flask import Flask, jsonify, request
    from hiplot.fetchers import NoFetcherFound, load_xp_with_fetchers
    from hiplot.render import get_index_html_template

    out = Path(out)
    open_readonly(out).close()  # fail now, clearly, if there is no usable database
    fetchers = [fetcher_for(out)]
    app = Flask(
        "quadsweep-dashboard",
        static_folder=str(Path(hip.__file__).parent / "static"),
        static_url_path="/static",
    )

    @app.route("/")
    def index():
        return get_index_html_template()

    @app.route("/data")
    def data():
        uri = request.args.get("uri", type=str)
        if not uri:
            return jsonify({"error": "missing uri"}), 400
        try:
            xp = load_xp_with_fetchers(fetchers, uri)
        except NoFetcherFound:
            return jsonify(
                {"error": f"unknown experiment {uri!r}; this dashboard serves only {experiment_uri(out)!r}"}
            ), 404
        xp.validate()
        return jsonify({"query": uri, "experiment": xp._asdict()})

    return app
