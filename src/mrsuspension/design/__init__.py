"""Delay-dependent design and analysis (the paper's Section III and beyond).

* :mod:`.exact` -- exact delay margins: Chen-Gu-Nett for one delay, and a
  scalar-channel delay with other delays fixed; crossings, directions,
  stability intervals.
* :mod:`.spectral` -- rightmost characteristic roots for several delays
  (Breda-Maset-Vermiglio collocation, Newton-polished).
* :mod:`.criteria` -- LMI analysis: Jensen, Wirtinger, Bessel-Legendre.
"""
from __future__ import annotations

from .criteria import (CRITERIA, CertifiedDelayResult, LmiCertificate, lmi_stability,
                       max_certified_delay)
from .exact import Crossing, DelayMarginResult, channel_delay_margin, delay_margin
from .spectral import RightmostRoots, rightmost_roots, spectral_delay_margin

__all__ = [
    "CRITERIA", "CertifiedDelayResult", "LmiCertificate", "lmi_stability", "max_certified_delay",
    "Crossing", "DelayMarginResult", "channel_delay_margin", "delay_margin",
    "RightmostRoots", "rightmost_roots", "spectral_delay_margin",
]
