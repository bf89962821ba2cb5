"""Live flights: the samples sent equal the campaign's file; pacing and lag on an injected clock."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from aoa_vs.dataset import flight_path, read_flight
from aoa_vs.errors import ConfigError, DataError
from aoa_vs.flightgen.campaign import run_campaign
from aoa_vs.flightgen.live import (
    MEASURE_EVERY_S,
    Emitter,
    FlightRef,
    Pacer,
    batch_steps,
    delay_steps,
    fly_live,
    live_task,
)
from aoa_vs.flightgen.scenario import parse_scenario

#: Three 6 s validation flights, each with a vane fault from 2-3 s on: (seed 5101) flight 0 a
#: lag, 1 a stuck vane, 2 a noise burst. The realistic chain unless a test appends [chain].
SCENARIO = """
name = "live-test"
aircraft = "rj90"
regime = "landing"
seed = 5101

[simulation]
max_attempts = 40

[splits.validation]
flights = 3
duration_s = 6.0

[conditions]
speed = "crew"
altitude_ft = [2500.0, 4000.0]

[turbulence]
level = "light"

[faults]                        # every validation flight, from 2-3 s on
onset_s = [2.0, 3.0]
probability = 1.0
splits = ["validation"]
stuck = { offset_deg = [2.0, 4.0] }
lag = { tau_s = [0.2, 0.5] }
noise = { std_deg = [0.5, 1.0], duration_s = [1.0, 2.0] }
"""
KINDS = {0: "lag", 1: "stuck", 2: "noise"}
IDEAL = '\n[chain]\npreset = "ideal"\n'


class FakeClock:
    """Wall clock that only sleeping moves (plus what a test adds)."""

    def __init__(self) -> None:
        self.t = 1000.0
        self.slept = 0.0

    def clock(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        assert s > 0
        self.t += s
        self.slept += s


def scenario(tmp_path: Path, extra: str = ""):
    path = tmp_path / "live-test.toml"
    path.write_text(SCENARIO + extra)
    return parse_scenario(tomllib.loads(SCENARIO + extra), str(path))


def parse(lines: list[str]) -> tuple[list[str], np.ndarray]:
    header = lines[0].rstrip("\n").split(",")
    return header, np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])


@pytest.fixture(scope="module", params=["realistic", "ideal"])
def campaign(request, tmp_path_factory):
    """The scenario (realistic or ideal chain) and its three flights written by the campaign."""
    root = tmp_path_factory.mktemp(f"live-{request.param}")
    sc = scenario(root, IDEAL if request.param == "ideal" else "")
    run_campaign([sc], root / "data", jobs=1)
    return sc, root / "data"


@pytest.mark.parametrize("index", sorted(KINDS))
def test_live_samples_equal_the_campaign_file(campaign, index):
    sc, data = campaign
    f = read_flight(flight_path(data, "landing", "validation", f"live-test-validation-{index:04d}"))
    assert f.meta.extra["faults"]["kind"] == KINDS[index]
    fake, lines = FakeClock(), []
    s = fly_live(live_task(sc, FlightRef("validation", index)), lines.append, speed=1.0,
                 clock=fake.clock, sleep=fake.sleep, threaded=False)
    header, values = parse(lines)
    ref = f.data.to_numpy(dtype=float)
    assert header == list(f.data.columns) and values.shape == ref.shape == (301, s.columns)
    # bit for bit, through the text lines (each value the shortest repr of its double)
    worst = np.argwhere(values.view(np.int64) != ref.view(np.int64))
    assert len(worst) == 0, (header[worst[0][1]], worst[0][0])
    # measured piecewise as the flight went (5 samples at a time at speed 1), not once
    assert s.measurements >= 301 // batch_steps(1.0) == 60
    assert s.final_s == (1.04 if sc.chain.vane_gust_lead else 0.02)
    # the fault is in the stream from its onset sample on, as in the file
    vane = values[:, header.index("alpha_vane_deg")]
    clean = values[:, header.index("alpha_vane_nofault_deg")]
    t = values[:, 0]
    onset = f.meta.extra["faults"]["onset_s"]
    assert np.array_equal(vane[t < onset], clean[t < onset])
    assert vane[np.argmax(t >= onset)] != clean[np.argmax(t >= onset)] or KINDS[index] == "lag"
    if KINDS[index] == "stuck":
        assert np.all(vane[t >= onset] == vane[np.argmax(t >= onset)])


def test_paced_flight_takes_its_duration_over_the_speed(campaign):
    """On the injected clock: every sample goes out at its due time, 1 / (50 speed) apart, and
    the paced part lasts (duration + delay) / speed."""
    sc, _ = campaign
    fake, times = FakeClock(), []
    speed = 8.0
    s = fly_live(live_task(sc, FlightRef("validation", 1)), lambda _ln: times.append(fake.t),
                 speed=speed, clock=fake.clock, sleep=fake.sleep, threaded=False)
    gaps = np.diff(times[1:])  # after the header
    np.testing.assert_allclose(gaps, 1 / (50 * speed), rtol=1e-9)
    assert s.lag.max_s == 0.0 and s.lag.late == 0
    assert s.delay_s == pytest.approx(s.final_s + (2 * batch_steps(speed) - 1) / 50)
    assert s.wall_s == pytest.approx(s.due_s, rel=1e-12)
    assert s.due_s == pytest.approx((6.0 + s.delay_s) / speed, rel=1e-12)


def test_delay_steps(tmp_path):
    assert delay_steps(scenario(tmp_path)) == 52  # 1 s tail + 2 steps
    assert delay_steps(scenario(tmp_path, IDEAL)) == 1


@pytest.mark.parametrize("text, words", [
    ("validation", "expected SPLIT:INDEX"),
    ("validation:-1", "expected SPLIT:INDEX"),
    ("validation:x", "expected SPLIT:INDEX"),
])
def test_flight_ref_syntax(text, words):
    with pytest.raises(ValueError, match=words):
        FlightRef.parse(text)
    assert FlightRef.parse(" estimation : 12 ") == FlightRef("estimation", 12)


@pytest.mark.parametrize("ref, words", [
    (FlightRef("estimation", 0), "the scenario has no split 'estimation' \\(it has validation\\)"),
    (FlightRef("validation", 3), "split 'validation' has 3 flight\\(s\\), index 0 to 2"),
])
def test_live_task_names_the_option(tmp_path, ref, words):
    with pytest.raises(ConfigError, match=f"live-test.toml: --live {ref}: {words}"):
        live_task(scenario(tmp_path), ref)


def test_pacer():
    fake = FakeClock()
    p = Pacer(4.0, fake.clock, fake.sleep)
    p.start(1.0)  # simulated second 1 is due now
    assert p.due(1.0) == fake.t and p.due(3.0) == fake.t + 0.5
    p.wait(3.0)
    assert fake.slept == pytest.approx(0.5)
    p.wait(2.0)  # already due: no sleep
    assert fake.slept == pytest.approx(0.5)
    unpaced = Pacer(math.inf, fake.clock, fake.sleep)
    unpaced.start(5.0)
    unpaced.wait(1e9)
    assert not unpaced.paced and fake.slept == pytest.approx(0.5)
    with pytest.raises(ValueError):
        Pacer(0.0)


def _synthetic(n: int, delay: int, speed: float, fake: FakeClock, cost_s: float = 0.0,
               **kw):
    """An emitter over a fake record: measuring at step k gives row j = (j, k)."""
    calls = []
    state = {"k": 0}

    def measure(_raw):
        fake.t += cost_s
        calls.append(state["k"])
        return np.column_stack([np.arange(n), np.full(n, state["k"])]).astype(float)

    lines, warnings = [], []
    em = Emitter(measure, n, 2, delay, n + delay, Pacer(speed, fake.clock, fake.sleep),
                 lambda ln: lines.append((fake.t, ln)), warnings.append, threaded=False, **kw)

    def fly():
        for k in range(1, n + delay + 1):
            state["k"] = k
            em.step(k, dict)
    return em, fly, calls, lines, warnings


def test_emitter_measures_a_sample_only_once_it_is_final():
    fake = FakeClock()
    em, fly, calls, lines, _ = _synthetic(40, 7, 2.0, fake)
    fly()
    rows = np.array([[float(v) for v in ln.split(",")] for _, ln in lines])
    assert rows[:, 0].tolist() == list(range(40))  # each once, in order
    assert np.all(rows[:, 1] >= rows[:, 0] + 7)  # measured at step >= j + delay
    assert em.batch == batch_steps(2.0) == math.ceil(MEASURE_EVERY_S * 50 * 2)
    assert len(calls) == em.measurements == math.ceil(40 / em.batch)
    # each sent at step j + send_delay on the schedule, none late
    t0 = lines[0][0] - em.send_delay / 100
    np.testing.assert_allclose([t for t, _ in lines], t0 + (np.arange(40) + em.send_delay) / 100)
    assert em.lag.max_s == 0.0


def test_a_slow_measurement_is_reported_not_dropped():
    fake = FakeClock()
    em, fly, _, lines, warnings = _synthetic(200, 3, 10.0, fake, cost_s=0.5)
    fly()
    assert [int(ln.split(",")[0].split(".")[0]) for _, ln in lines] == list(range(200))
    assert em.lag.max_s >= 0.5 - 2 * em.batch / 500 and em.lag.late > 0
    assert warnings and "late (the machine does not keep up with speed 10)" in warnings[0]


def test_sender_thread_sends_everything_and_hands_errors_to_the_loop():
    n = 30
    lines = []
    em = Emitter(lambda _r: np.arange(2.0 * n).reshape(n, 2), n, 2, 2, n + 2, Pacer(math.inf),
                 lines.append)
    for k in range(1, n + 3):
        em.step(k, dict)
    assert len(lines) == n and lines[-1] == f"{2.0 * n - 2!r},{2.0 * n - 1!r}\n"

    def broken(_line):
        raise DataError("reader gone")

    em = Emitter(lambda _r: np.zeros((n, 2)), n, 2, 2, n + 2, Pacer(math.inf), broken)
    with pytest.raises(DataError, match="reader gone"):
        for k in range(1, n + 3):
            em.step(k, dict)
