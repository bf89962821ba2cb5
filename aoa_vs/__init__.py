"""aoa-vs: an angle-of-attack virtual sensor designed with the FP-NARX methodology.

The pipeline has one subpackage per stage, talking through files with documented schemas:

- :mod:`aoa_vs.flightgen`: JSBSim flight campaigns -> Parquet flight logs (``aoa-vs generate``)
- :mod:`aoa_vs.ingest`: external flight-test logs -> the same Parquet contract (``aoa-vs import``)
- :mod:`aoa_vs.ident`: FROLS/ERR/SDC structure selection and functional pooling (``aoa-vs fit``)
- :mod:`aoa_vs.assess`: metrics, baselines, figures and the report (``aoa-vs validate``)
- :mod:`aoa_vs.monitor`: vane fault detection on the virtual-sensor residual (``aoa-vs monitor``)

:mod:`aoa_vs.dataset` holds the file contract every stage relies on.
"""

__version__ = "0.1.0"
