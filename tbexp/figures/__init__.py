"""The paper's figures as functions returning matplotlib Figures (Agg; no I/O, no plt.show)."""

from .style import new_figure
from .tb import tb_energy_figure
from .velocity import velocity_envelope_figure

__all__ = ["new_figure", "tb_energy_figure", "velocity_envelope_figure"]
