"""mrsuspension: delay-aware control of MR-damper semi-active suspensions.

The package follows Zhu et al., "Delay-dependent sliding mode variable
structure control of vehicle magneto-rheological semi-active suspension",
IEEE Access 10 (2022), doi:10.1109/ACCESS.2022.3173605, with the errata of
``docs/errata.md`` applied and documented where they act (each with its
evidence and the test that checks it).

Layers, bottom to top. A module imports only from layers below its own,
never from its own layer's other entries or from above, function-level
imports included; there are no import cycles
(``tests/test_import_contract.py`` checks both):

1. ``errors``, ``_jsonutil``, ``_layout``, ``counter_rng``, ``_process``, ``mathfn``
2. ``_validate``, ``_files``, ``engine`` (the compile machinery of the kernels)
3. ``params``, ``actuator``, ``roads``, ``preview_sensor``
4. ``model``, ``damper``, ``metrics``, ``records`` (lab CSV and damper files)
5. ``dynamics``
6. ``control``
7. ``estimation`` (the observer, health and fault steps both engines run)
8. ``simulate``, ``design``
9. ``summary``, ``sensing``, ``lab``
10. ``vehicle``, ``runtime``, ``export``, ``sweep``, ``experiments``
11. ``optimal``
12. ``report``
13. ``cli``
14. ``__main__``
"""
from __future__ import annotations

from .params import Actuator, SigmoidDamper, Vehicle

__all__ = ["Vehicle", "SigmoidDamper", "Actuator", "__version__"]
__version__ = "0.1.0"
