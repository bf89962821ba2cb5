"""Identification: the FP-NARX virtual sensor (paper section 3).

``FitConfig`` (settings, Table 1 defaults), ``FPNARX`` (the estimator: phase (a) structure by
ERR/SDC, phase (b) functional pooling, free-run simulation, JSON), ``load_model`` and
``fit_dataset`` (one regime of an aoa-vs dataset). The numerics live in small modules:
:mod:`.candidates`, :mod:`.kernel` (one flight's factor of ``[P kron ell | y]``), :mod:`.frols`,
:mod:`.grouped` (FP-aware selection), :mod:`.pooling`, :mod:`.simulate`, :mod:`.blocks`
(per-flight reductions), :mod:`.flights`, :mod:`.threads` (BLAS threads), :mod:`.inputs`
(input ranking) and :mod:`.synthetic` (known-answer systems).
"""

from .config import FitConfig
from .model import FPNARX, load_model
from .workflow import fit_dataset

__all__ = ["FitConfig", "FPNARX", "load_model", "fit_dataset"]
