"""The exported C monitor raises its alarms at the samples the Python monitor does."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from aoa_vs.export import export
from aoa_vs.monitor.calibration import dvane_step, vane_changes
from aoa_vs.runtime import OnboardSensor
from aoa_vs.runtime.pipeline import VANE_COLUMN

from .cbuild import build, needs_cc, python_output, run_check

pytestmark = needs_cc

STATS = ("cusum_mean_up_norm", "cusum_mean_down_norm", "cusum_variance_norm", "cusum_stuck_norm")


def assert_c_matches(exes, onboard, data: pd.DataFrame, name: str
                     ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Both C builds (double, float) alarm at the same samples, with the same test and class,
    as the Python monitor on flight ``data``; the double build's statistics equal it to 1e-9.
    The Python output and the double build's."""
    py = python_output(onboard, data)
    outs = []
    for k, exe in enumerate(exes):
        c = run_check(exe, data)
        assert list(c.columns) == list(py.columns)
        np.testing.assert_array_equal(c["alarm_bool"], py["alarm_bool"], name)
        assert (c["alarm_test"] == py["alarm_test"]).all(), name
        assert (c["fault_class"] == py["fault_class"]).all(), name
        if k == 0:  # double: the statistics themselves
            for s in STATS:
                np.testing.assert_allclose(c[s], py[s], rtol=1e-9, atol=1e-9)
        outs.append(c)
    return py, outs[0]


@pytest.fixture(scope="module")
def builds(faults, tmp_path_factory):
    folder = tmp_path_factory.mktemp("c-monitor") / "export"
    export(faults.models["paper"], folder, faults.monitor)
    return build(folder), build(folder, single=True)


def test_alarms_at_the_same_samples_in_double_and_float(faults, builds):
    onboard = OnboardSensor.from_files(faults.models["paper"], faults.monitor)
    classes = []
    for f in faults.flights("estimation", "validation"):
        py, _ = assert_c_matches(builds, onboard, f.data, f.flight_id)
        faulty = f.meta.extra.get("faults") is not None
        assert bool(py["alarm_bool"].any()) == faulty, f.flight_id
        if faulty:
            classes.append(py["fault_class"].iloc[-1])
    assert len(classes) == 6 and all(classes)


# --- the held-vane stuck test (a vane read through a slower bus: NoiseModel.dvane_step > 1) ---

HOLD = 3  # samples the test flights' vane is held for (a 16.7 Hz bus read at 50 Hz)


def hold_vane(data: pd.DataFrame, m: int = HOLD, phase: int = 1) -> pd.DataFrame:
    """The flight with its vane sample-and-held for ``m`` samples, the first refresh at sample
    ``phase`` (so the refreshes do not fall on the stuck test's samples i % m == 0)."""
    v = data[VANE_COLUMN].to_numpy()
    k = np.arange(v.size)
    out = data.copy()
    out[VANE_COLUMN] = v[np.where(k < phase, k, phase + (k - phase) // m * m)]
    return out


@pytest.fixture(scope="module")
def held(faults, tmp_path_factory):
    """The fault campaign with a held vane, its monitor re-calibrated for the vane's step
    (``dvane_step`` and ``sigma_dvane_deg`` as :func:`calibrate` finds them on the held
    estimation vanes; the residual statistics of the campaign's monitor), the C builds."""
    root = tmp_path_factory.mktemp("c-monitor-held")
    flights = [(f.flight_id, f.meta.extra.get("faults"), hold_vane(f.data))
               for f in faults.flights("estimation", "validation")]
    vanes = [d[VANE_COLUMN].to_numpy() for _, faulty, d in flights if faulty is None]
    step = dvane_step(vanes)
    assert step == HOLD
    doc = json.loads(Path(faults.monitor).read_text())
    doc["noise_model"]["dvane_step"] = step
    doc["noise_model"]["sigma_dvane_deg"] = min(
        float(np.sqrt(np.mean(vane_changes(v, step) ** 2))) for v in vanes)
    monitor = root / "monitor-held.json"
    monitor.write_text(json.dumps(doc))
    folder = root / "export"
    export(faults.models["paper"], folder, monitor)
    assert f"#define AOA_VS_MONITOR_DVANE_STEP {HOLD} " in (folder / "aoa_vs_monitor.h").read_text()
    return monitor, flights, folder, (build(folder), build(folder, single=True))


def test_held_vane_alarms_at_the_same_samples_in_double_and_float(faults, held):
    monitor, flights, _, builds = held
    onboard = OnboardSensor.from_files(faults.models["paper"], monitor)
    assert onboard.monitor.noise.dvane_step == HOLD
    h_stuck = onboard.monitor.thresholds_.h_stuck
    n_stuck = 0
    for flight_id, faulty, data in flights:
        py, c = assert_c_matches(builds, onboard, data, flight_id)
        # the stuck statistic moves once every HOLD samples only
        moves = np.flatnonzero(np.diff(c["cusum_stuck_norm"].to_numpy()))
        assert moves.size and np.all(np.diff(moves) % HOLD == 0), flight_id
        assert bool(py["alarm_bool"].any()) == (faulty is not None), flight_id
        if faulty is not None and faulty["kind"] == "stuck":
            # the mean test alarms first on these offsets; the stepped stuck test crosses
            # its threshold too and names the fault
            assert py["cusum_stuck_norm"].max() > h_stuck, flight_id
            assert py["fault_class"].iloc[-1] == "stuck", flight_id
            n_stuck += 1
    assert n_stuck == 2


RESET_PROGRAM = r"""
#include <stdio.h>
#include "aoa_vs_monitor.h"

static void state(const aoa_vs_monitor_state *m)
{
    int k;
    printf("state %ld %d %d %d %.17g %.17g %.17g %.17g %.17g %ld %ld %ld %ld %ld %d %d %d",
           m->i, m->started, m->v_head, m->v_len, (double)m->r_prev, (double)m->s_mean_up,
           (double)m->s_mean_down, (double)m->s_variance, (double)m->s_stuck, m->zero_stuck,
           m->alarm_index, m->onset_index, (long)m->buf_len, (long)m->buf_head, m->test,
           m->fault_class, m->stuck_seen);
    for (k = 0; k < AOA_VS_MONITOR_DVANE_STEP; ++k) {
        printf(" %.17g", (double)m->v_hist[k]);
    }
    printf(" %.17g %.17g\n", (double)m->buf_dv[0], (double)m->xm);
}

int main(void)
{
    static double vane[100000], vs[100000];
    aoa_vs_monitor_state m;
    aoa_vs_monitor_output o;
    int n = 0, k, pass;
    while (n < 100000 && scanf("%lf %lf", &vane[n], &vs[n]) == 2) {
        ++n;
    }
    aoa_vs_monitor_init(&m);
    state(&m);
    for (pass = 0; pass < 2; ++pass) {
        for (k = 0; k < n; ++k) {
            aoa_vs_monitor_step(&m, (aoa_vs_real)vane[k], (aoa_vs_real)vs[k], &o);
            printf("%d %d %d %ld %ld %.17g %.17g\n", o.alarm, o.test, o.fault_class,
                   o.alarm_index, o.onset_index, (double)o.variance, (double)o.stuck);
        }
        state(&m);
        aoa_vs_monitor_reset(&m);
        state(&m);
    }
    return 0;
}
"""


def test_reset_restores_the_initial_state(faults, held):
    """After a stuck-vane alarm, reset clears the ring and the rest: the state reads as
    after init, and the flight run again gives the same outputs sample for sample."""
    monitor, flights, folder, _ = held
    src = folder.parent / "reset"
    src.mkdir()
    for name in ("aoa_vs_sensor.h", "aoa_vs_sensor.c", "aoa_vs_monitor.h", "aoa_vs_monitor.c"):
        shutil.copy(folder / name, src / name)
    (src / "reset_check.c").write_text(RESET_PROGRAM)
    exe = build(src)
    _, _, data = next(f for f in flights if f[1] is not None and f[1]["kind"] == "stuck")
    onboard = OnboardSensor.from_files(faults.models["paper"], monitor)
    alpha = python_output(onboard, data)["alpha_vs_deg"].to_numpy()
    ok = np.isfinite(alpha)
    pairs = np.column_stack([data[VANE_COLUMN].to_numpy()[ok], alpha[ok]])
    text = "\n".join(f"{v:.17g} {a:.17g}" for v, a in pairs) + "\n"
    r = subprocess.run([str(exe)], input=text, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    n = len(pairs)
    assert len(lines) == 2 * (n + 2) + 1
    init, first = lines[0], lines[1:n + 1]
    after_alarm, after_reset = lines[n + 1], lines[n + 2]
    second = lines[n + 3:2 * n + 3]
    assert first[-1].split()[0] == "1"  # the alarm latched ...
    assert after_alarm != init
    assert after_reset == init          # ... and reset cleared it, ring included
    assert second == first
    assert lines[-1] == init


def test_calibrated_phase_reference_alarms_at_the_same_samples(faults, builds, tmp_path):
    """A monitor whose mean test takes the calibrated-phase reference from 10 s on
    (``MonitorConfig.calibrated_after_s``, as ``aoa-vs monitor`` sets it for a model with an
    in-flight calibration): the C build switches at the same sample as the Python one, and
    the switch changes the statistic (the plain monitor's differs after 10 s)."""
    doc = json.loads(Path(faults.monitor).read_text())
    doc["config"]["calibrated_after_s"] = 10.0
    # a calibrated-phase shift of its own (other than the default 2.5 deg in the window, 2 after)
    doc["config"]["bias_deg"], doc["config"]["bias_calibrated_deg"] = 3.0, 2.0
    doc["config"]["centre_window"] = False  # the switch alone (the centring: below)
    monitor = tmp_path / "monitor-cal.json"
    monitor.write_text(json.dumps(doc))
    doc["config"]["calibrated_after_s"] = None  # the same design without the switch
    no_switch = tmp_path / "monitor-plain.json"
    no_switch.write_text(json.dumps(doc))
    folder = tmp_path / "export"
    export(faults.models["paper"], folder, monitor)
    assert "#define CAL_FROM 500L" in (folder / "aoa_vs_monitor.c").read_text()
    assert "#define CENTRE_WINDOW 0" in (folder / "aoa_vs_monitor.c").read_text()
    exes = build(folder), build(folder, single=True)
    onboard = OnboardSensor.from_files(faults.models["paper"], monitor)
    plain = OnboardSensor.from_files(faults.models["paper"], no_switch)
    assert onboard.monitor.calibrated_from == 500
    changed = 0
    for f in faults.flights("estimation", "validation"):
        py, _ = assert_c_matches(exes, onboard, f.data, f.flight_id)
        before = python_output(plain, f.data)
        n = 500 + int(np.argmax(np.isfinite(py["alpha_vs_deg"].to_numpy())))  # first sample
        np.testing.assert_array_equal(before["cusum_mean_up_norm"][:n],
                                      py["cusum_mean_up_norm"][:n])
        changed += not np.allclose(before["cusum_mean_up_norm"][n:], py["cusum_mean_up_norm"][n:])
    assert changed >= 10


def test_variance_test_own_scale_alarms_at_the_same_samples(faults, tmp_path):
    """A monitor whose variance test has its own inflation (``NoiseModel.
    variance_inflation``, as the extreme-value rule calibrates each test on its own): the C
    build scales that test by ``SIGMA_E_VAR_DEG`` as the Python one does, the mean test is
    untouched and the variance statistic differs from a monitor with one inflation."""
    doc = json.loads(Path(faults.monitor).read_text())
    nm = doc["noise_model"]
    nm["variance_inflation"] = 1.3 * nm["inflation"]
    monitor = tmp_path / "monitor-var.json"
    monitor.write_text(json.dumps(doc))
    nm["variance_inflation"] = None
    same = tmp_path / "monitor-one.json"
    same.write_text(json.dumps(doc))
    folder = tmp_path / "export"
    export(faults.models["paper"], folder, monitor)
    src = (folder / "aoa_vs_monitor.c").read_text()
    sigma_e = float(src.split("#define SIGMA_E_DEG R(")[1].split(")")[0])
    sigma_v = float(src.split("#define SIGMA_E_VAR_DEG R(")[1].split(")")[0])
    assert sigma_v == pytest.approx(1.3 * sigma_e, rel=1e-12)
    exes = build(folder), build(folder, single=True)
    onboard = OnboardSensor.from_files(faults.models["paper"], monitor)
    one = OnboardSensor.from_files(faults.models["paper"], same)
    changed = 0
    for f in faults.flights("estimation", "validation"):
        py, _ = assert_c_matches(exes, onboard, f.data, f.flight_id)
        ref = python_output(one, f.data)
        np.testing.assert_array_equal(ref["cusum_mean_up_norm"], py["cusum_mean_up_norm"])
        changed += not np.allclose(ref["cusum_variance_norm"], py["cusum_variance_norm"])
    assert changed >= 10


def test_centred_window_alarms_at_the_same_samples(faults, tmp_path):
    """The window's residual centred on its running mean (``MonitorConfig.centre_window``,
    before ``CAL_FROM``): the C build centres as the Python one does, up to the same sample;
    the statistics differ from the uncentred monitor's inside the window."""
    doc = json.loads(Path(faults.monitor).read_text())
    doc["config"]["calibrated_after_s"] = 10.0
    doc["config"]["centre_window"] = True
    monitor = tmp_path / "monitor-centre.json"
    monitor.write_text(json.dumps(doc))
    doc["config"]["centre_window"] = False
    uncentred = tmp_path / "monitor-uncentred.json"
    uncentred.write_text(json.dumps(doc))
    folder = tmp_path / "export"
    export(faults.models["paper"], folder, monitor)
    assert "#define CENTRE_WINDOW 1" in (folder / "aoa_vs_monitor.c").read_text()
    exes = build(folder), build(folder, single=True)
    onboard = OnboardSensor.from_files(faults.models["paper"], monitor)
    plain = OnboardSensor.from_files(faults.models["paper"], uncentred)
    changed = 0
    for f in faults.flights("estimation", "validation"):
        py, _ = assert_c_matches(exes, onboard, f.data, f.flight_id)
        ref = python_output(plain, f.data)
        n = 500 + int(np.argmax(np.isfinite(py["alpha_vs_deg"].to_numpy())))
        changed += not np.allclose(ref["cusum_mean_up_norm"][:n], py["cusum_mean_up_norm"][:n])
    assert changed >= 10
