# the session campaigns of the runtime, export and stream tests
from ..runtime.campaigns import demo, faults  # noqa: F401
