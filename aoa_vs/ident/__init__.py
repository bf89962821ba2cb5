"""Identification: the FP-NARX virtual sensor (paper section 3).

``FitConfig`` (settings, Table 1 defaults), ``FPNARX`` (the estimator: phase (a) structure by
ERR/SDC, phase (b) functional pooling, free-run simulation, JSON), ``load_model`` and
``fit_dataset`` (one regime of an aoa-vs dataset). The numerics live in small modules:
:mod:`.candidates`, :mod:`.frols`, :mod:`.pooling`, :mod:`.simulate`, :mod:`.blocks`
(per-flight pooling reduction), :mod:`.flights`, :mod:`.inputs` (input ranking) and
:mod:`.synthetic` (known-answer systems).
"""

from .config import FitConfig
from .model import FPNARX, load_model
from .workflow import fit_dataset

__all__ = ["FitConfig", "FPNARX", "load_model", "fit_dataset"]
