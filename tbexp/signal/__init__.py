"""Signal analysis of a free response: the time-bandwidth (T-B) chain of the paper.

Pure functions on numpy arrays (SPEC section 4, paper eq. (2), appendix A3):
:func:`envelope`, :func:`rms_bandwidth`, :func:`storage_time`, :func:`tb_product`,
:func:`time_bandwidth` and :func:`velocity_acceleration`.
"""

from .bandwidth import rms_bandwidth, rms_bandwidth_moments
from .differentiate import velocity_acceleration
from .envelope import Envelope, envelope, velocity_maxima
from .product import PAPER_NORMALIZATION, TBProduct, TBResult, tb_product, time_bandwidth
from .storage import storage_time
