"""Flight-test logs into the dataset contract (``aoa-vs import``).

:func:`import_logs` reads CSV, whitespace-separated ASCII and MATLAB v5 logs
(:mod:`.readers`), maps their channels to contract columns with a TOML mapping
(:mod:`.mapping`, expressions in :mod:`.expr`, units in :mod:`.units`), checks them
(:mod:`.checks`), resamples or filters where asked (:mod:`.resample`) and writes them with
:func:`aoa_vs.dataset.write_flight`. :mod:`.loo` assesses a fit configuration by leaving one
imported manoeuvre out at a time.
"""

import importlib

# Imported on first use (PEP 562), so that .expr loads without the importer's pandas: the
# on-board runtime (aoa_vs.runtime) compiles the fit configuration's derived signals with it.
_WHERE = {
    "ImportedFlight": ".importer", "build_flights": ".importer", "import_logs": ".importer",
    "Mapping": ".mapping", "load_mapping": ".mapping",
}


def __getattr__(name: str):
    if name in _WHERE:
        return getattr(importlib.import_module(_WHERE[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["ImportedFlight", "Mapping", "build_flights", "import_logs", "load_mapping"]
