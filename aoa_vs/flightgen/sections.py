"""The optional scenario tables the generator knows, registered with the scenario parser.

Imported by the package (``aoa_vs/flightgen/__init__.py``), so every scenario read through
``aoa_vs.flightgen.scenario`` knows them, while scenario.py itself imports none of the modules
that extend it.

``[faults]`` (see :mod:`aoa_vs.flightgen.faults`): on the splits it names, a flight draws a
vane fault from its own stream; the fault-free vane signal is kept as
``alpha_vane_nofault_deg`` and ``alpha_vane_deg`` carries the fault. Every flight of a scenario
with the table gets both columns, faulty or not, so the campaign has one schema.

``[weight_entry]`` (see :mod:`aoa_vs.flightgen.weight_entry`): gross-weight entry errors on
``gross_weight_fms_lbs``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .faults import FaultCampaign, apply_vane_fault, draw_fault, parse_fault_config
from .scenario import register_section
from .weight_entry import apply_weight_entry, parse_weight_entry


def apply_faults(columns: dict[str, np.ndarray], campaign: FaultCampaign,
                 rng: np.random.Generator, split: str) -> dict[str, Any] | None:
    """Inject the flight's vane fault; return its record for the metadata (or None)."""
    # Draw on every split so that enabling faults on one split never shifts another's.
    spec = draw_fault(campaign, rng)
    if not campaign.applies_to(split):
        spec = None
    clean = columns["alpha_vane_deg"]
    columns["alpha_vane_nofault_deg"] = clean.copy()
    columns["alpha_vane_deg"] = apply_vane_fault(columns["time_s"], clean, spec)
    return None if spec is None else spec.to_dict()


register_section("faults", parse_fault_config, apply_faults)
register_section("weight_entry", parse_weight_entry, apply_weight_entry)
