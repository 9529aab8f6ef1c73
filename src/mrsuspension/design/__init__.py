"""Delay-dependent design and analysis (the paper's Section III and beyond).

* :mod:`.lmi` -- gain synthesis of Eq. 18-19 (repaired: nominal and L2-gain),
  the critical delay of Eq. 19-20 by scan + bisection, the paper's K
  analysed, and Jensen/Wirtinger synthesis in descriptor form.
* :mod:`.criteria` -- LMI analysis: Jensen, Wirtinger, Bessel-Legendre.
* :mod:`.exact` -- exact delay margins: Chen-Gu-Nett for one delay, and a
  scalar-channel delay with other delays fixed; crossings, directions,
  stability intervals.
* :mod:`.spectral` -- rightmost characteristic roots for several delays
  (Breda-Maset-Vermiglio collocation, Newton-polished).
* :mod:`.loops` -- the linearised closed loops of Controller I, Controller II
  and Smith, and their exact margins.
* :mod:`.summary` -- the report's critical-delay table as plain data.
"""
from __future__ import annotations

from .criteria import (CRITERIA, CertifiedDelayResult, LmiCertificate, lmi_stability,
                       max_certified_delay)
from .exact import Crossing, DelayMarginResult, channel_delay_margin, delay_margin
from .lmi import (PAPER_CRITICAL_DELAY, CriticalDelayResult, DesignResult, critical_delay,
                  design_gain)
from .loops import (LinearLoop, controller_loop, controller_margin, dd_smc_loop, eq12_loop,
                    loop_of, margin_of, smc_loop, smith_loop)
from .spectral import RightmostRoots, rightmost_roots, spectral_delay_margin
from .summary import controller_margins, critical_delay_table

__all__ = [
    "CRITERIA", "CertifiedDelayResult", "LmiCertificate", "lmi_stability", "max_certified_delay",
    "Crossing", "DelayMarginResult", "channel_delay_margin", "delay_margin",
    "PAPER_CRITICAL_DELAY", "CriticalDelayResult", "DesignResult", "critical_delay",
    "design_gain",
    "LinearLoop", "controller_loop", "controller_margin", "dd_smc_loop", "eq12_loop", "smc_loop",
    "smith_loop", "loop_of", "margin_of",
    "RightmostRoots", "rightmost_roots", "spectral_delay_margin",
    "controller_margins", "critical_delay_table",
]
