"""The exported C monitor raises its alarms at the samples the Python monitor does."""

from __future__ import annotations

import numpy as np
import pytest

from aoa_vs.export import export
from aoa_vs.runtime import OnboardSensor

from .cbuild import build, needs_cc, python_output, run_check

pytestmark = needs_cc

STATS = ("cusum_mean_up_norm", "cusum_mean_down_norm", "cusum_variance_norm", "cusum_stuck_norm")


@pytest.fixture(scope="module")
def builds(faults, tmp_path_factory):
    folder = tmp_path_factory.mktemp("c-monitor") / "export"
    export(faults.models["paper"], folder, faults.monitor)
    return build(folder), build(folder, single=True)


def test_alarms_at_the_same_samples_in_double_and_float(faults, builds):
    onboard = OnboardSensor.from_files(faults.models["paper"], faults.monitor)
    classes = []
    for f in faults.flights("estimation", "validation"):
        py = python_output(onboard, f.data)
        for k, exe in enumerate(builds):
            c = run_check(exe, f.data)
            assert list(c.columns) == list(py.columns)
            np.testing.assert_array_equal(c["alarm_bool"], py["alarm_bool"])
            assert (c["alarm_test"] == py["alarm_test"]).all()
            assert (c["fault_class"] == py["fault_class"]).all()
            if k == 0:  # double: the statistics themselves
                for s in STATS:
                    np.testing.assert_allclose(c[s], py[s], rtol=1e-9, atol=1e-9)
        faulty = f.meta.extra.get("faults") is not None
        assert bool(py["alarm_bool"].any()) == faulty, f.flight_id
        if faulty:
            classes.append(py["fault_class"].iloc[-1])
    assert len(classes) == 6 and all(classes)
