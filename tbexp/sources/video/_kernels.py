"""The video kernels in use: compiled (numba) or their plain references, as :mod:`._switch` selects.

The modules that run the kernels (:mod:`.detect`, :mod:`.look`, :mod:`.camera`,
:mod:`.locate`, :mod:`.match`) import them from here, never from the kernel modules.
"""

from __future__ import annotations

from ._match_kernels import shifts
from ._motion import median_network
from ._switch import COMPILED, KERNELS

if COMPILED:
    from ._match_kernels import climb, climb_peak, kernel_terms, masked_correlation, smear
    from ._morphology import closed_filled
    from ._motion import (
        abs_difference,
        count_at_most,
        median_background,
        motion_boxes,
        opened_motion,
        reduce_sums_into,
        rescale_to_uint8,
        sample_median,
    )
    from ._silhouette import silhouette
    from ._texture import lk_texture
else:
    from ._reference import (
        abs_difference,
        climb,
        climb_peak,
        closed_filled,
        count_at_most,
        kernel_terms,
        lk_texture,
        masked_correlation,
        median_background,
        motion_boxes,
        opened_motion,
        reduce_sums_into,
        rescale_to_uint8,
        sample_median,
        silhouette,
        smear,
    )

__all__ = ["KERNELS", "abs_difference", "climb", "climb_peak", "closed_filled", "count_at_most", "kernel_terms", "lk_texture",
           "masked_correlation", "median_background", "median_network", "motion_boxes", "opened_motion",
           "reduce_sums_into", "rescale_to_uint8", "sample_median", "shifts", "silhouette", "smear"]
