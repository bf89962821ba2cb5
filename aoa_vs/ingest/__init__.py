"""Flight-test logs into the dataset contract (``aoa-vs import``).

:func:`import_logs` reads CSV, whitespace-separated ASCII and MATLAB v5 logs
(:mod:`.readers`), maps their channels to contract columns with a TOML mapping
(:mod:`.mapping`, expressions in :mod:`.expr`, units in :mod:`.units`), checks them
(:mod:`.checks`), resamples or filters where asked (:mod:`.resample`) and writes them with
:func:`aoa_vs.dataset.write_flight`. :mod:`.loo` assesses a fit configuration by leaving one
imported manoeuvre out at a time.
"""

from .importer import ImportedFlight, build_flights, import_logs
from .mapping import Mapping, load_mapping

__all__ = ["ImportedFlight", "Mapping", "build_flights", "import_logs", "load_mapping"]
