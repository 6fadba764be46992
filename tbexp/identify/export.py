"""Identified parameters as a case config (the format of ``conf/case/*.yaml``), as data or YAML text."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from .fit import Identification

__all__ = ["case_config", "case_yaml"]


def case_config(
    ident: Identification,
    *,
    name: str = "mycase",
    description: str | None = None,
    length: float | None = None,
    barrier: Mapping[str, Any] | None = None,
    angles_deg: Sequence[float] | None = None,
) -> dict[str, Any]:
    """The identified values as a case mapping in the format of ``conf/case/case1.yaml``.

    ``barrier`` (optional) overrides the barrier block (``enabled``, ``clearance``,
    ``restitution``, ``side``, ``chatter_velocity``); by default it is the shipped base's,
    disabled (Case 1). ``length`` defaults to the base's, ``angles_deg`` to the Case 1 grid.

    Parameters
    ----------
    ident : Identification
        The identified ω0, λ, μ and the stiffness model.
    name : str
        The case name.
    description : str or None
        Its description; default: says it was identified.
    length : float or None
        L (m); default: the shipped base's.
    barrier : mapping of str to Any, or None
        Overrides of the barrier block.
    angles_deg : sequence of float or None
        Release angles (degrees); default: Case 1's.

    Returns
    -------
    dict of str to Any
        The case config (loadable by :func:`tbexp.model.case_model`).
    """
    from ..model.cases import base_case, load_case

    base = base_case()
    bar = dict(base["barrier"])
    if barrier:
        bar.update(dict(barrier))
    return {
        "name": str(name),
        "description": description or f"{name}: identified from a measured record (tbexp.identify)",
        "stiffness": ident.stiffness,
        "omega0": float(ident.omega0),
        "viscous": float(ident.viscous),
        "friction": float(ident.friction),
        "length": float(base["length"] if length is None else length),
        "barrier": bar,
        "magnets": dict(base["magnets"]),
        "angles_deg": [float(a) for a in (load_case("case1")["angles_deg"] if angles_deg is None else angles_deg)],
    }


def case_yaml(ident: Identification, **kwargs: Any) -> str:
    """:func:`case_config` as YAML text, with the fit and the uncertainties in a comment header.

    The text is ``yaml.safe_dump`` of the mapping (no file I/O): a complete case that also
    loads without the shipped ``_base.yaml``.

    Parameters
    ----------
    ident : Identification
        As :func:`case_config`.
    **kwargs : Any
        The keywords of :func:`case_config`.

    Returns
    -------
    str
        The YAML text.
    """
    import yaml

    cfg = case_config(ident, **kwargs)
    head = (
        f"# {cfg['name']}: identified by tbexp.identify (paper eq. 5, appendix A4).\n"
        f"# fit: R² = {ident.r2:.6f}, residual rms = {math.degrees(ident.residual_rms):.3g} deg, "
        f"n = {ident.n}, window {ident.window[0]:.3g}-{ident.window[1]:.4g} s\n"
        f"# omega0 = {ident.omega0:.6g} ± {ident.omega0_std:.3g} rad/s, "
        f"viscous = {ident.viscous:.6g} ± {ident.viscous_std:.3g} 1/s, "
        f"friction = {ident.friction:.6g} ± {ident.friction_std:.3g} rad/s^2\n"
        f"# corr(viscous, friction) = {ident.corr('viscous', 'friction'):+.3f}\n"
    )
    return head + yaml.safe_dump(cfg, sort_keys=False, allow_unicode=True, default_flow_style=None, width=10_000)
