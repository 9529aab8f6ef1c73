"""Compile machinery shared by the quarter-car and the vehicle kernels.

:mod:`.jit` registers the shared elementwise functions for compiled callers
(numba's ``register_jitable``), types parameter layouts, and writes each
kernel variant to a module file of its own that numba's disk cache stamps;
:mod:`.lanes` is the ``<8 x double>`` lane type the quarter-car kernel
advances eight scenarios with; :mod:`.driver` is the chunk loop both engines'
drivers run. Nothing here imports numba until a kernel is used.
"""
