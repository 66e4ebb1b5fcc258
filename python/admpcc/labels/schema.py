"""The columns of a label row, with their Parquet types (one schema for every part)."""

from __future__ import annotations

import pyarrow as pa

from ..model import ETA_NAMES, STATE_NAMES
from ..paiml.features import PAPER_FEATURES

Q_NAMES = ("c", "l", "v")
_F, _I, _S, _B = pa.float64(), pa.int64(), pa.string(), pa.bool_()
_VAL = [(f"val_{w}_{k}", t) for w in ("q", "q0") for k, t in
        (("progress_H", _F), ("progress_2H", _F), ("crash_step", _I), ("crash_theta", _F), ("failures", _I))]

LABEL_SCHEMA = pa.schema(
    [("id", _S), ("mu", _F), ("theta", _F), ("lap_frac", _F)]
    + [(n, _F) for n in STATE_NAMES] + [(f"eta_{n}", _F) for n in ETA_NAMES]
    + [(f"f_{n}", _F) for n in PAPER_FEATURES]
    + [(f"q0_{n}", _F) for n in Q_NAMES] + [(f"q_{n}", _F) for n in Q_NAMES]
    + [("l_first", _F), ("l_best", _F), ("accepted", _I), ("rejected", _I), ("newton_steps", _I),
       ("fallbacks", _I), ("recentred", _I), ("status", _S), ("reason", _S)]
    + _VAL + [("val_gain", _F), ("valid", _B), ("seconds", _F), ("settings_hash", _S)]
)
"""Columns: the state's ``id``, ``mu``, ``theta``, lap fraction, state and ``eta``; the PaIML
features ``f_*``; the start ``q0_*`` and the best ``q_*`` of Algorithm 1, ``l`` first and best,
candidates accepted and rejected, Newton steps, fallbacks, re-centred rollouts; ``status``
(``ok`` or ``failed``) and ``reason``; the validation ``val_*`` (:mod:`admpcc.labels.task`),
``valid``; the label's seconds and the settings hash."""


def complete_row(row: dict) -> dict:
    """``row`` with every column of :data:`LABEL_SCHEMA` (``None`` where it has none)."""
    return {name: row.get(name) for name in LABEL_SCHEMA.names}
