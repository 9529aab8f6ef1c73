"""Lab records (CSV) and damper files: see :mod:`mrsuspension.records`.

The reader sits below the controllers (an open-loop current file is a
record), so it lives in :mod:`mrsuspension.records`; this module keeps the
``mrsuspension.lab.io`` names.
"""
from __future__ import annotations

from ..records import (QUANTITIES, UNITS, LabRecord, load_damper, parse_assignments, read_record,
                       save_damper, write_record)

__all__ = ["QUANTITIES", "UNITS", "LabRecord", "read_record", "write_record",
           "parse_assignments", "load_damper", "save_damper"]
