"""Flight-test logs into the dataset contract (``aoa-vs import``).

:func:`import_logs` reads CSV, whitespace-separated ASCII and MATLAB v5 logs and folders with
one file per channel (:mod:`.readers`), keeps the samples the mapping selects, maps their
channels to contract columns with a TOML mapping (:mod:`.mapping`, expressions and conditions
in :mod:`.expr`, units in :mod:`.units`), checks them
(:mod:`.checks`), resamples or filters where asked (:mod:`.resample`) and writes them with
:func:`aoa_vs.dataset.write_flight`. Assessing a fit configuration on imported flights by
leaving one out at a time is :mod:`aoa_vs.assess.loo`.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .importer import ImportedFlight, build_flights, import_logs
    from .mapping import Mapping, load_mapping

__all__ = ["ImportedFlight", "Mapping", "build_flights", "import_logs", "load_mapping"]

# imported on first use (PEP 562): a fit that only parses a derived-signal expression
# (:mod:`.expr`) does not pay for the importer's pandas
_LAZY = {"ImportedFlight": "importer", "build_flights": "importer", "import_logs": "importer",
         "Mapping": "mapping", "load_mapping": "mapping"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
