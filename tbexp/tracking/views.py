"""Saved views of the MLflow UI (3.18): Fig. 4 and the angle table, one link each.

MLflow 3.18's experiment page restores a whole view (search filter, grouping, columns and
the chart cards with their axes) from an experiment tag ``mlflow.sharedViewState.<key>``
when the page's URL carries ``viewStateShareKey=<key>``; the same tags are listed as saved
views in the page's header. The UI's GenAI / Model-training mode comes from the URL
parameter ``workflowType=machine_learning`` before the browser's stored choice
(``localStorage["mlflow.workflowType_v1"]``), and the charts open with
``compareRunsMode=CHART``. Read from the UI bundle of mlflow 3.18.2
(``mlflow/server/js/build/static/js``): the ``viewStateShareKey`` hook, the
``workflowType`` provider and the ``RunsChartsLineCardConfig`` fields.

The views (:func:`fig4_view`, :func:`angles_view`) are plain JSON; :func:`save_views`
writes them as experiment tags, :func:`view_link` builds the link that opens one.
"""

from __future__ import annotations

import json
import time
import urllib.parse
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["SHARED_VIEW_PREFIX", "FIG4_CHARTS", "ENERGY_SECTION", "THETA_SECTION", "UNITS", "TB_METRICS", "fig4_view", "angles_view", "envelope",
           "view_link", "ui_base_url", "save_views", "sweep_views"]

SHARED_VIEW_PREFIX = "mlflow.sharedViewState."

#: The unit of each T-B metric, one everywhere (the analyzers' units; J kg⁻¹ m⁻² is the paper's energy).
UNITS = {"bandwidth": "rad/s", "storage_time": "s", "tb_product": "1", "tb_product_normalized": "1",
         "input_energy": "J kg⁻¹ m⁻²", "theta0_deg": "deg"}

#: The five T-B metrics of an angle run (each as ``<metric>_mean`` and ``<metric>_std``).
TB_METRICS = ("bandwidth", "storage_time", "tb_product", "tb_product_normalized", "input_energy")

#: Fig. 4's panels: the metric and its title.
FIG4_CHARTS = (("bandwidth", "bandwidth Δω"), ("storage_time", "storage time Δt"),
               ("tb_product_normalized", "normalised product ΔtΔω/1.75"))

#: The sections' titles: the x axes' quantities and units (MLflow labels a Step axis "Step").
ENERGY_SECTION = "Fig. 4 vs input energy (log; Step = µJ kg⁻¹ m⁻²) ± std"
THETA_SECTION = "Fig. 4 vs θ0 (fig4/theta0_deg, degrees) ± std"

_OTHER_FIG4 = ("fig4/tb_product", "fig4/input_energy", "fig4/theta0_deg")


def _line(uuid: str, section: str, metric: str, title: str, x_metric: str, log_x: bool) -> dict:
    """A line chart card (``RunsChartsLineCardConfig``) of ``metric`` against the metric ``x_metric``."""
    return {"uuid": uuid, "type": "LINE", "runsCountToCompare": 100, "metricSectionId": section, "deleted": False,
            "isGenerated": False, "displayName": title, "metricKey": metric, "selectedMetricKeys": [metric],
            "lineSmoothness": 0, "xAxisScaleType": "log" if log_x else "linear", "scaleType": "linear",
            "range": {"xMin": None, "xMax": None, "yMin": None, "yMax": None}, "xAxisKey": "metric",
            "selectedXAxisMetricKey": x_metric, "displayPoints": True, "yAxisKey": "metric",
            "yAxisExpressions": [], "ignoreOutliers": False, "useGlobalXaxisKey": False,
            "useGlobalLineSmoothing": False}


def _hidden(uuid: str, section: str, metric: str) -> dict:
    """A deleted card: keeps MLflow from generating a chart of ``metric`` in the view."""
    card = _line(uuid, section, metric, metric, "", False)
    card.update(deleted=True, xAxisKey="step", selectedXAxisMetricKey="", useGlobalXaxisKey=True)
    return card


def _ui_state(search: str, charts: list, sections: list, group_tag: str | None, columns: Sequence[str] = ()) -> dict:
    return {
        "searchFilter": search, "orderByKey": "tags.`mlflow.runName`", "orderByAsc": True, "startTime": "ALL",
        "lifecycleFilter": "Active", "modelVersionFilter": "All Runs", "datasetsFilter": [],
        "selectedColumns": list(columns), "runsHiddenMode": "SHOW_ALL", "compareRunCharts": charts,
        "compareRunSections": sections, "isAccordionReordered": True, "useGroupedValuesInCharts": True,
        "hideEmptyCharts": True, "runListHidden": False, "viewMaximized": False,
        "groupBy": ({"aggregateFunction": "average", "groupByKeys": [{"mode": "tag", "groupByData": group_tag}]}
                    if group_tag else None),
        "groupsExpanded": {},
        "globalLineChartConfig": {"xAxisKey": "step", "lineSmoothness": 0, "selectedXAxisMetricKey": ""},
    }


def fig4_view(search: str) -> dict:
    """Fig. 4 as MLflow charts over the *band* runs matching ``search``, grouped by ``job``.

    Two sections: the three panels against input energy (J kg⁻¹ m⁻², log x) and the same
    against θ0 (degrees). Each job is one group: its line is the mean, its band mean ± std.

    Parameters
    ----------
    search : str
        An MLflow search filter (``tags.`tbexp.kind` = 'band'`` and more).
    """
    energy, theta = "tbexp-fig4-energy", "tbexp-fig4-theta0"
    # MLflow 3.18 draws a log x axis only against Step (a metric x axis is always linear): the
    # fig4/* steps are the input energy in µJ kg⁻¹ m⁻² (:func:`tbexp.experiment.jobs.joblog.energy_step`)
    charts = [_line(f"tbexp-energy-{m}", energy, f"fig4/{m}", f"{t} ({UNITS[m]}) vs input energy (log)", "", True)
              for m, t in FIG4_CHARTS]
    for c in charts:
        c["xAxisKey"] = "step"
    charts += [_line(f"tbexp-theta0-{m}", theta, f"fig4/{m}", f"{t} ({UNITS[m]}) vs θ0 (deg)", "fig4/theta0_deg", False)
               for m, t in FIG4_CHARTS]
    charts += [_hidden(f"tbexp-hidden-{k.split('/')[1]}", energy, k) for k in _OTHER_FIG4]
    # one chart per row: a card's legend is two lines high, and "<job> (<metric>)" per group must fit
    sections = [{"uuid": energy, "name": ENERGY_SECTION, "display": True, "isReordered": True, "columns": 1,
                 "cardHeight": 380},
                {"uuid": theta, "name": THETA_SECTION, "display": True, "isReordered": True, "columns": 1,
                 "cardHeight": 380}]
    return _ui_state(search, charts, sections, "job")


def angles_view(search: str) -> dict:
    """The angle runs' table with the mean and std of the five T-B metrics as columns.

    Parameters
    ----------
    search : str
        An MLflow search filter (``tags.`tbexp.kind` = 'angle'`` and more).
    """
    cols = ["params.`case`", "params.`theta0_deg`", "tags.`job`"]
    cols += [f"metrics.`{m}_{s}`" for m in TB_METRICS for s in ("mean", "std")]
    return _ui_state(search, [], [], None, cols)


def envelope(name: str, state: Mapping[str, Any], now_ms: int | None = None) -> str:
    """The tag value MLflow's saved views use: ``{"name", "createdAt", "updatedAt", "state": <JSON text>}``."""
    t = int(time.time() * 1000) if now_ms is None else int(now_ms)
    return json.dumps({"name": name, "createdAt": t, "updatedAt": t, "state": json.dumps(state)}, ensure_ascii=False)


def ui_base_url(tracking_uri: str) -> str:
    """Where the MLflow UI of a store is served: the server itself, or ``mlflow ui``'s default address."""
    if tracking_uri.startswith(("http://", "https://")):
        return tracking_uri.rstrip("/")
    return "http://127.0.0.1:5000"


def view_link(base_url: str, experiment_id: str, key: str, *, charts: bool = True) -> str:
    """The link that opens the saved view ``key`` in the Model-training mode (the chart view if ``charts``).

    >>> view_link("http://127.0.0.1:5000", "1", "tbexp-fig4-x")
    'http://127.0.0.1:5000/#/experiments/1/runs?viewStateShareKey=tbexp-fig4-x&workflowType=machine_learning&compareRunsMode=CHART'
    """
    q = {"viewStateShareKey": key, "workflowType": "machine_learning", "compareRunsMode": "CHART" if charts else "TABLE"}
    return f"{base_url.rstrip('/')}/#/experiments/{experiment_id}/runs?{urllib.parse.urlencode(q)}"


def save_views(client: Any, experiment_id: str, views: Mapping[str, tuple[str, Mapping[str, Any]]]) -> None:
    """Write ``{key: (name, state)}`` as the experiment's saved views (one tag each).

    Parameters
    ----------
    client : mlflow.tracking.MlflowClient
        The store's client.
    experiment_id : str
        The experiment.
    views : mapping of str to (str, mapping)
        The view key (letters, digits, ``-``), its display name and its state.
    """
    from ._mlflow import retry

    for key, (name, state) in views.items():
        retry(client.set_experiment_tag, experiment_id, f"{SHARED_VIEW_PREFIX}{key}", envelope(name, state))


def sweep_views(label: str, key: str, search: str) -> dict[str, tuple[str, dict]]:
    """The saved views of a set of jobs (``search`` selects their runs by tag): Fig. 4 and the angles.

    Parameters
    ----------
    label : str
        The views' name (the sweep's or the job's).
    key : str
        Their key's stem (``tbexp-<run id>``).
    search : str
        A filter on run tags that selects the jobs (``tags.`tbexp.sweep_run` = '…'``).
    """
    return {f"{key}-fig4": (f"Fig. 4: {label}"[:200], fig4_view(f"tags.`tbexp.kind` = 'band' and {search}")),
            f"{key}-angles": (f"angles: {label}"[:200], angles_view(f"tags.`tbexp.kind` = 'angle' and {search}"))}
