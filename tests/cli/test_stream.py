"""`aoa-vs stream` on a recorded flight, line by line: stdin, UDP, and JSBSim's own socket."""

from __future__ import annotations

import queue
import socket
import subprocess
import sys
import threading
import time

import jsbsim
import numpy as np
import pytest

from aoa_vs.ident import load_model
from aoa_vs.monitor.evaluate import run_series
from aoa_vs.runtime import load_monitor_spec
from tests.runtime.campaigns import demo, faults  # noqa: F401  (session fixtures)

TIMEOUT = 60.0  # s: a shared, loaded machine


class Stream:
    """``aoa-vs stream`` in a subprocess; stdout lines collected as they come."""

    def __init__(self, *args):
        self.proc = subprocess.Popen([sys.executable, "-m", "aoa_vs", "stream", *map(str, args)],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, bufsize=1)
        self.lines: queue.Queue[str] = queue.Queue()
        self.errors: queue.Queue[str] = queue.Queue()
        for pipe, q in ((self.proc.stdout, self.lines), (self.proc.stderr, self.errors)):
            threading.Thread(target=lambda p=pipe, q=q: [q.put(x) for x in p], daemon=True
                             ).start()

    def line(self) -> str:
        return self.lines.get(timeout=TIMEOUT)

    def port(self) -> int:
        err = self.errors.get(timeout=TIMEOUT)
        assert "listening on UDP" in err, err
        return int(err.strip().rsplit(":", 1)[1])

    def finish(self) -> tuple[list[str], str]:
        rc = self.proc.wait(timeout=TIMEOUT)
        rest = []
        while not self.lines.empty():
            rest.append(self.lines.get())
        err = "".join(iter_queue(self.errors))
        assert rc == 0, err
        return rest, err


def iter_queue(q):
    while not q.empty():
        yield q.get()


def _rows(frame, columns):
    return [",".join(repr(float(v)) for v in row) for row in frame[columns].to_numpy().tolist()]


def _estimates(lines, header):
    cols = header.strip().split(",")
    table = [ln.strip().split(",") for ln in lines]
    return {c: [r[k] for r in table] for k, c in enumerate(cols)}


def test_stdin_line_by_line_equals_batch(demo):  # noqa: F811
    f = demo.flights("validation")[2]
    model = load_model(demo.models["paper"])
    s = Stream(demo.models["paper"])
    header = s.line()
    assert header.startswith("time_s,alpha_vs_deg,dalpha_vs_dlnw_deg,sensor_status")
    cols = list(f.data.columns)
    s.proc.stdin.write(",".join(cols) + "\n")
    out = []
    for row in _rows(f.data, cols):  # lock-step: each output line before the next input
        s.proc.stdin.write(row + "\n")
        s.proc.stdin.flush()
        out.append(s.line())
    s.proc.stdin.close()
    rest, err = s.finish()
    assert not rest and f"{len(f)} sample(s)" in err
    est = _estimates(out, header)
    lag = model.max_lag_
    assert est["sensor_status"][:lag] == ["warmup"] * lag
    alpha = np.array(est["alpha_vs_deg"], dtype=float)
    assert np.max(np.abs(alpha[lag:] - model.simulate(f))) <= 1e-12


def test_stdin_with_a_calibrated_model_equals_the_batch_calibration(demo):  # noqa: F811
    from aoa_vs.runtime.calibration import (
        calibrate_flight,
        calibration_of,
        estimate_and_sensitivity,
    )

    f = demo.flights("validation")[1]
    model = load_model(demo.models["calibrated"])
    cal = calibration_of(model)
    r = subprocess.run([sys.executable, "-m", "aoa_vs", "stream", str(demo.models["calibrated"])],
                       input=f.data.to_csv(index=False, float_format="%.17g"),
                       capture_output=True, text=True, timeout=TIMEOUT)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0].startswith("time_s,alpha_vs_deg,alpha_vs_cal_deg,dalpha_vs_dlnw_deg,")
    est = _estimates(lines[1:], lines[0])
    y, s = estimate_and_sensitivity(model, f, cal.design.weight_column)
    d = f.data
    tr = calibrate_flight(cal, y, s, d["alpha_vane_deg"], d["q_dps"], d["tas_kt"])
    got = np.array(est["alpha_vs_cal_deg"], dtype=float)
    np.testing.assert_array_equal(np.isnan(got), np.isnan(tr.calibrated_deg))
    after = np.isfinite(got)
    assert after.sum() > 1000 and np.abs(got[after] - tr.calibrated_deg[after]).max() <= 1e-12
    assert est["cal_status"][-1] == tr.final.status == "calibrated"
    w = np.array(est["cal_weight_error_pct"], dtype=float)
    assert w[-1] == pytest.approx(100 * tr.final.weight_error, abs=1e-10)
    assert "calibration calibrated at t=29.98 s (window): weight error" in r.stderr
    # and without it
    r = subprocess.run([sys.executable, "-m", "aoa_vs", "stream", str(demo.models["calibrated"]),
                        "--no-calibration", "--max-samples", "3"],
                       input=d.to_csv(index=False), capture_output=True, text=True,
                       timeout=TIMEOUT)
    assert r.returncode == 0 and "alpha_vs_cal_deg" not in r.stdout


def test_stdin_with_the_monitor_alarms_where_the_batch_monitor_does(faults):  # noqa: F811
    model = load_model(faults.models["paper"])
    mspec = load_monitor_spec(faults.monitor)
    f = faults.flights("validation")[0]
    text = f.data.to_csv(index=False, float_format="%.17g")
    r = subprocess.run([sys.executable, "-m", "aoa_vs", "stream", str(faults.models["paper"]),
                        "--monitor", str(faults.monitor)], input=text, capture_output=True,
                       text=True, timeout=TIMEOUT)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    est = _estimates(lines[1:], lines[0])
    alarm = np.array(est["alarm_bool"], dtype=int).astype(bool)
    lag = model.max_lag_
    run = run_series(f.data["time_s"].to_numpy()[lag:], f.data["alpha_vane_deg"].to_numpy()[lag:],
                     model.simulate(f), mspec.noise, mspec.config)
    first = [e.alarm_time_s for e in run.events if e.detector == "cusum"][0]
    assert float(est["time_s"][int(np.argmax(alarm))]) == first
    assert alarm[int(np.argmax(alarm)):].all()  # latched
    assert est["fault_class"][-1] != ""


def test_udp_in_jsbsims_format_equals_batch(demo):  # noqa: F811
    f = demo.flights("validation")[1]
    model = load_model(demo.models["paper"])
    s = Stream(demo.models["paper"], "--udp", 0, "--idle-timeout", TIMEOUT,
               "--max-samples", 400)
    port = s.port()
    header = s.line()
    cols = ["time_s", *load_model(demo.models["paper"]).required_columns_]
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.sendto((f"<LABELS> ,Time,{','.join(cols[1:])}\n").encode(), ("127.0.0.1", port))
    out = []
    for row in _rows(f.data.iloc[:400], cols):  # one sample per datagram, in lock-step
        tx.sendto((row + "\n").encode(), ("127.0.0.1", port))
        out.append(s.line())
    tx.close()
    s.finish()
    alpha = np.array(_estimates(out, header)["alpha_vs_deg"], dtype=float)
    lag = model.max_lag_
    ref = model.simulate(f)[: 400 - lag]
    assert np.max(np.abs(alpha[lag:] - ref)) <= 1e-12


OUTPUT_XML = """<?xml version="1.0"?>
<output name="localhost" type="SOCKET" protocol="UDP" port="{port}" rate="50">
  <property caption="gross_weight_fms_lbs"> inertia/weight-lbs </property>
  <property caption="az_g"> accelerations/Nz </property>
  <property caption="qbar_psf"> aero/qbar-psf </property>
  <property caption="elevator_deg"> fcs/elevator-pos-deg </property>
  <property caption="stabilizer_deg"> fcs/pitch-trim-cmd-norm </property>
  <property caption="q_dps"> velocities/q-rad_sec </property>
  <property caption="ax_g"> accelerations/Nx </property>
  <property caption="mach_mach"> velocities/mach </property>
</output>
"""


def test_jsbsim_socket_output_drives_the_stream(demo, tmp_path, monkeypatch):  # noqa: F811
    """JSBSim's own UDP output (header datagram, 7-digit fields): one estimate per datagram.
    The stock c172x is no rj90, so the numbers only show that the stream reads JSBSim."""
    monkeypatch.chdir(tmp_path)  # the c172x writes its own CSV output into the working folder
    s = Stream(demo.models["paper"], "--udp", 0, "--idle-timeout", 5, "--max-samples", 50)
    port = s.port()
    header = s.line()
    xml = tmp_path / "out.xml"
    xml.write_text(OUTPUT_XML.format(port=port))
    fdm = jsbsim.FGFDMExec(None)
    fdm.set_debug_level(0)
    fdm.load_model("c172x")
    fdm["ic/h-sl-ft"], fdm["ic/vc-kts"] = 3000.0, 100.0
    assert fdm.set_output_directive(str(xml))
    fdm.set_dt(1.0 / 100.0)
    fdm.run_ic()
    for _ in range(100):  # 1 s: 50 output lines at 50 Hz
        fdm.run()
        time.sleep(0.001)
    out = [s.line() for _ in range(50)]
    s.finish()
    est = _estimates(out, header)
    lag = load_model(demo.models["paper"]).max_lag_
    assert est["sensor_status"] == ["warmup"] * lag + ["ok"] * (50 - lag)
    t = np.array(est["time_s"], dtype=float)
    np.testing.assert_allclose(np.diff(t), 0.02, atol=1e-6)
    assert np.isfinite(np.array(est["alpha_vs_deg"][lag:], dtype=float)).all()


@pytest.mark.parametrize("args, words", [
    (["nope.json"], "nope.json: no such model file"),
])
def test_bad_model_is_one_line(args, words):
    r = subprocess.run([sys.executable, "-m", "aoa_vs", "stream", *args], input="",
                       capture_output=True, text=True, timeout=TIMEOUT)
    assert r.returncode == 2 and r.stderr.strip().splitlines() == [f"aoa-vs: error: {words}"]


def test_header_lacking_a_column_is_one_line(demo):  # noqa: F811
    r = subprocess.run([sys.executable, "-m", "aoa_vs", "stream", str(demo.models["paper"])],
                       input="time_s,az_g\n0,1\n", capture_output=True, text=True,
                       timeout=TIMEOUT)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines()[-1].startswith("aoa-vs: error: stdin: the stream lacks")
