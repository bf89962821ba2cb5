"""`aoa-vs generate --live`: the stream equals the campaign's file, over stdout and UDP, and the
whole loop JSBSim -> stream -> sensor + monitor raises the alarm where the batch monitor does."""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pytest

from aoa_vs.cli import main
from aoa_vs.dataset import flight_path, read_flight
from aoa_vs.ident import load_model
from aoa_vs.monitor.evaluate import run_series
from aoa_vs.runtime import load_monitor_spec
from tests.cli.test_stream import Stream, _estimates
from tests.flightgen.test_live import SCENARIO, parse
from tests.runtime.campaigns import faults  # noqa: F401  (session fixture)

TIMEOUT = 120.0  # s: a shared, loaded machine
AOA_VS = [sys.executable, "-m", "aoa_vs"]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """tests/flightgen/test_live.py's scenario (realistic chain, three 6 s faulty flights)."""
    root = tmp_path_factory.mktemp("live-cli")
    scen = root / "live-test.toml"
    scen.write_text(SCENARIO)
    main(["generate", str(scen), "--out", str(root / "data"), "--jobs", "1", "--quiet"])
    return scen, root / "data"


def _file(data, index, name="live-test"):
    return read_flight(flight_path(data, "landing", "validation", f"{name}-validation-{index:04d}"))


def test_live_to_stdout_equals_the_campaign_file(tiny):
    scen, data = tiny
    speed = 20.0
    t = time.monotonic()
    r = subprocess.run([*AOA_VS, "generate", str(scen), "--live", "validation:1", "--speed",
                        str(speed)], capture_output=True, text=True, timeout=TIMEOUT)
    wall = time.monotonic() - t
    assert r.returncode == 0, r.stderr
    header, values = parse(r.stdout.splitlines(keepends=True))
    f = _file(data, 1)
    ref = f.data.to_numpy(dtype=float)
    assert header == list(f.data.columns)
    assert values.shape == ref.shape and np.array_equal(values.view(np.int64), ref.view(np.int64))
    err = r.stderr.strip().splitlines()
    assert err[0].startswith("aoa-vs generate: flying live-test-validation-0001 live "
                             "(attempt 0, 6 s, fault stuck from ")
    assert err[-1].endswith("equal to the batch flight, bit for bit")
    assert "301 samples x 62 columns" in err[-1] and "at speed 20" in err[-1]
    # paced: never faster than the schedule, (6 s + 1.04 s + two 0.1 s batches) / 20
    assert wall >= (6.0 + 1.04 + 0.2) / speed


def test_live_over_udp_into_stream_equals_batch(tiny, faults):  # noqa: F811
    scen, data = tiny
    f = _file(data, 2)
    model = load_model(faults.models["paper"])
    s = Stream(faults.models["paper"], "--udp", 0, "--max-samples", len(f), "--idle-timeout",
               TIMEOUT)
    port = s.port()
    header = s.line()
    r = subprocess.run([*AOA_VS, "generate", str(scen), "--live", "validation:2", "--to",
                        f"udp://127.0.0.1:{port}", "--speed", "4", "--quiet"],
                       capture_output=True, text=True, timeout=TIMEOUT)
    assert r.returncode == 0 and r.stdout == "", r.stderr
    assert "to udp://127.0.0.1:" in r.stderr and "bit for bit" in r.stderr
    out = [s.line() for _ in range(len(f))]
    _, err = s.finish()
    assert f"{len(f)} sample(s)" in err
    alpha = np.array(_estimates(out, header)["alpha_vs_deg"], dtype=float)
    lag = model.max_lag_
    assert np.max(np.abs(alpha[lag:] - model.simulate(f))) <= 1e-12


def test_live_loop_with_a_stuck_vane_alarms_where_the_batch_monitor_does(faults):  # noqa: F811
    """JSBSim -> generate --live -> stream -> sensor + monitor, on the ideal-chain fault
    campaign of tests/cli/test_monitor.py (its tiny-campaign monitor raises no false alarm)."""
    f = next(f for f in faults.flights("validation") if f.meta.extra["faults"]["kind"] == "stuck")
    onset = f.meta.extra["faults"]["onset_s"]
    gen = subprocess.Popen([*AOA_VS, "generate", str(faults.scenario), "--live",
                            f"validation:{f.meta.extra['index']}", "--speed", "10"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    stream = subprocess.Popen([*AOA_VS, "stream", str(faults.models["paper"]), "--monitor",
                               str(faults.monitor)], stdin=gen.stdout, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
    gen.stdout.close()  # the stream holds the pipe's read end
    out, err = stream.communicate(timeout=TIMEOUT)
    gen_err = gen.communicate(timeout=TIMEOUT)[1].decode()
    assert gen.returncode == 0 and stream.returncode == 0, gen_err + err
    assert "bit for bit" in gen_err and f"{len(f)} sample(s)" in err
    lines = out.splitlines()
    est = _estimates(lines[1:], lines[0])
    t = np.array(est["time_s"], dtype=float)
    alarm = np.array(est["alarm_bool"], dtype=int).astype(bool)
    np.testing.assert_array_equal(t, f.data["time_s"].to_numpy())
    # the batch monitor on the same flight (the file aoa-vs generate wrote)
    model = load_model(faults.models["paper"])
    mspec = load_monitor_spec(faults.monitor)
    lag = model.max_lag_
    run = run_series(f.data["time_s"].to_numpy()[lag:], f.data["alpha_vane_deg"].to_numpy()[lag:],
                     model.simulate(f), mspec.noise, mspec.config)
    first = min(e.alarm_time_s for e in run.events if e.detector == "cusum")
    k = int(np.argmax(alarm))
    assert alarm.any() and t[k] == first and t[k] >= onset
    assert alarm[k:].all() and not alarm[:k].any()  # latched, none before the fault
    assert est["fault_class"][-1] == "stuck"


@pytest.mark.parametrize("args, words", [
    (["--live", "validation"], "Invalid value for '--live': expected SPLIT:INDEX (e.g. "
                               "validation:3), got 'validation'"),
    (["--live", "validation:3"], "--live validation:3: split 'validation' has 3 flight(s), "
                                 "index 0 to 2"),
    (["--live", "structure:0"], "--live structure:0: the scenario has no split 'structure'"),
    (["--live", "validation:0", "--to", "tcp://127.0.0.1:5"],
     "Invalid value for '--to': expected - or udp://HOST:PORT, got 'tcp://127.0.0.1:5'"),
    (["--live", "validation:0", "--to", "udp://127.0.0.1"], "expected - or udp://HOST:PORT"),
    (["--live", "validation:0", "--to", "udp://127.0.0.1:99999"],
     "expected - or udp://HOST:PORT"),
    (["--live", "validation:0", "--speed", "0"],
     "Invalid value for '--speed': expected a factor > 0 or max, got '0'"),
    (["--live", "validation:0", "--speed", "fast"], "expected a factor > 0 or max"),
    (["--live", "validation:0", "--out", "x"],
     "--live flies one flight to --to and writes no dataset: drop --out"),
    (["--speed", "2", "--out", "x"], "--to and --speed go with --live"),
    (["--live", "validation:0", "TWICE"], "--live flies one flight of one SCENARIO, got 2"),
])
def test_bad_live_options_are_a_few_lines(tiny, tmp_path, monkeypatch, capsys, args, words):
    scen, _ = tiny
    monkeypatch.chdir(tmp_path)
    args = [str(scen) if a == "TWICE" else a for a in args]
    with pytest.raises(SystemExit) as exc:
        main(["generate", str(scen), *args])
    out, err = capsys.readouterr()
    assert exc.value.code == 2 and out == ""
    assert words in err and len(err.strip().splitlines()) <= 4, err
    assert not (tmp_path / "x").exists()
