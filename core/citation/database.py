"""The Citation envelope database on-line (seed 001 Fig. 1): where it lives and how it is opened.

The store holds the cases of core/citation/cases.py, built by core/envdb/build.py; the generic
reader core/envdb/interpolate.py interpolates over any "L" of flight conditions, and what the
Citation adds is the paper's corner of that L (Mach 0.4 at sea level, Sec. V-VI) and the store's
default path.
"""

from __future__ import annotations

import os

from core.citation.cases import REFERENCE_ALTITUDE_M, REFERENCE_MACH
from core.envdb.interpolate import EnvelopeDatabase
from core.envdb.store import EnvelopeStore

DEFAULT_STORE = os.environ.get("SFE_CITATION_DB", "citation_envelopes.zarr")


def open_database(motion: str, store: EnvelopeStore | str = DEFAULT_STORE) -> EnvelopeDatabase:
    """The interpolating reader of one motion ("longitudinal" | "lateral") of a Citation store."""
    return EnvelopeDatabase(store, motion, corner=(REFERENCE_MACH, REFERENCE_ALTITUDE_M))
