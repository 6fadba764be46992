"""MLflow logging of an identification run (the only identification code that talks to MLflow).

One run per identification, in the experiment ``identification`` by default:

- params: the source, the fitted parameter names, the fit window, the initial guesses;
- metrics: ω0, λ, μ, offset, θ0 with ``*_std`` (standard uncertainties from the Jacobian),
  the pairwise correlations ``corr_a_b``, R², residual rms; ``validation_r2`` when a
  validation record was given; the restitution estimates when given;
- artifacts: the figures as PNG (``figures/<name>.png``), ``identification.json`` and,
  when written, the case YAML.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

__all__ = ["log_identification"]


def _finite(x: Any) -> bool:
    try:
        return math.isfinite(float(x))
    except (TypeError, ValueError):
        return False


#: metric name -> attribute of a :class:`~tbexp.identify.Restitution` estimate
_RESTITUTION = {"restitution_mean": "mean", "restitution_spread": "std", "restitution_weighted": "weighted",
                "restitution_weighted_std": "weighted_std", "barrier_angle": "barrier_angle",
                "barrier_angle_spread": "barrier_angle_std"}
#: metric name -> attribute of a :class:`~tbexp.identify.RestitutionFit`
_RESTITUTION_FIT = {"restitution_fit": "restitution", "restitution_fit_std": "restitution_std",
                    "barrier_angle_fit": "barrier_angle", "barrier_angle_fit_std": "barrier_angle_std",
                    "restitution_fit_r2": "r2"}


def _named(obj: Any, names: Mapping[str, str]) -> dict[str, Any]:
    return {metric: getattr(obj, attr) for metric, attr in names.items()}


def log_identification(
    ident,
    *,
    tracking_uri: str,
    experiment: str = "identification",
    run_name: str | None = None,
    validation=None,
    restitution=None,
    restitution_fit=None,
    figures: Mapping[str, Any] | None = None,
    case_yaml: str | None = None,
    params: Mapping[str, Any] | None = None,
    tags: Mapping[str, str] | None = None,
) -> str:
    """Log an identification (and optional validation/restitution) as one MLflow run.

    Parameters
    ----------
    ident : tbexp.identify.fit.Identification
        The fit.
    tracking_uri : str
        MLflow tracking URI (e.g. ``sqlite:///path/mlflow.db`` or ``http://127.0.0.1:5000``).
    experiment : str
        The experiment to log into.
    run_name : str, optional
        The run's name (default ``identification``).
    validation : tbexp.identify.GoodnessOfFit, optional
        The fit checked on another record (``validation_*`` metrics).
    restitution : tbexp.identify.Restitution, optional
        The restitution estimated from the impacts (``restitution_*``, ``barrier_angle*``).
    restitution_fit : tbexp.identify.RestitutionFit, optional
        The restitution fitted on the whole record (``restitution_fit*``, ``barrier_angle_fit*``).
    figures : mapping of str to matplotlib.figure.Figure, optional
        ``{name: figure}``, saved as ``figures/<name>.png``.
    case_yaml : str, optional
        Text of the written case config, logged as ``case.yaml``.
    params : mapping of str to Any, optional
        Extra params (e.g. the source).
    tags : mapping of str to str, optional
        Extra tags.

    Returns
    -------
    str
        The run id.
    """
    from .mlflow_tracker import MlflowTracker

    tracker = MlflowTracker(tracking_uri, experiment)
    with tracker.run(run_name or "identification", {"tbexp.kind": "identification", **dict(tags or {})}) as run:
        rid = run.run_id
        p = {
            "fitted": ",".join(ident.names),
            "stiffness": ident.stiffness,
            "window_start_s": f"{ident.window[0]:.6g}",
            "window_end_s": f"{ident.window[1]:.6g}",
            "decay_shape": ident.initial.decay_shape,
            "guess_omega0": f"{ident.initial.omega0:.8g}",
            "guess_viscous": f"{ident.initial.viscous:.8g}",
            "guess_friction": f"{ident.initial.friction:.8g}",
            "success": str(ident.success),
        }
        p.update({k: str(v)[:6000] for k, v in dict(params or {}).items()})
        metrics = {k: v for k, v in ident.as_dict().items() if _finite(v)}
        if validation is not None:
            metrics["validation_r2"] = float(validation.r2)
            metrics["validation_residual_rms"] = float(validation.residual_rms)
            metrics["validation_theta0"] = float(validation.theta0)
        if restitution is not None:
            metrics.update(_named(restitution, _RESTITUTION), restitution_n_impacts=float(len(restitution.impacts)))
        if restitution_fit is not None:
            metrics.update(_named(restitution_fit, _RESTITUTION_FIT))
        metrics = {k: float(v) for k, v in metrics.items() if _finite(v)}
        run.log(metrics=metrics, params=p)
        summary: dict[str, Any] = dict(metrics)
        summary["names"] = list(ident.names)
        summary["correlation"] = [[float(x) for x in row] for row in ident.correlation]
        summary["covariance"] = [[float(x) for x in row] for row in ident.covariance]
        artifacts: dict[str, Any] = {"identification.json": json.dumps(summary, indent=2)}
        if case_yaml is not None:
            artifacts["case.yaml"] = case_yaml
        for name, fig in (figures or {}).items():
            artifacts[f"figures/{name}.png"] = fig
        run.log_artifacts(artifacts)
    return rid
