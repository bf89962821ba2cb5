"""Flight generation: scenarios, the JSBSim flight loop, the measurement chain, campaigns."""

# The generator's optional scenario tables (e.g. [faults]) register themselves with the
# scenario parser here, so that scenario.py does not import the modules that extend it.
from . import sections  # noqa: F401
