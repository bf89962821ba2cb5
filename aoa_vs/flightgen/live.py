"""One scenario flight flown live: JSBSim paced to the wall clock, each sample sent when final.

``aoa-vs generate SCENARIO --live SPLIT:INDEX --to -|udp://HOST:PORT --speed N`` (the CLI in
:mod:`aoa_vs.cli.generate`; ``docs/onboard.md``, "The live loop").

What is sent: a header line naming the flight file's columns (``time_s`` first, the names of
:mod:`aoa_vs.dataset`), then one line per 50 Hz sample, the row of that flight file, each
value the shortest decimal that reads back to the same double. These are the samples
``aoa-vs generate`` writes for the flight (same scenario, seed, split and index): the
measurement chain, the sensor errors and the vane fault included. How that holds:

1. **Pre-flight.** The campaign flies attempt 0, 1, ... of a flight until one stays inside the
   envelope, and the chain takes two constants over the whole record (the vane's arm from the
   mean CG, its natural frequency from the mean EAS). Neither is known before the flight ends,
   so the flight is first flown once at full speed exactly as the campaign flies it
   (:func:`~.campaign.run_task`, into a temporary folder): that gives the attempt, the two
   constants and the reference file. Nothing of it is sent.
2. **Live.** The accepted attempt is flown again, paced. After every 50 Hz step the loop
   offers its record so far (:data:`~.flight.StepHook`): full length, the rows not flown yet
   holding the last flown value. The batch measurement (:func:`~.flight.measure_flight`) of
   that record, with the two constants fixed, gives sample ``j`` its batch value once
   everything ``j`` depends on is flown: every stage is causal (sensor lags and vane dynamics
   start at rest at the first sample, bus words are the newest received, noise is drawn for
   the full length from the same streams, a fault acts from its onset sample) except the
   vane's gust lead, which reads the turbulence ``l / V`` ahead, never more than the
   :data:`~.flight.TAIL_S` flown past the log (the chain refuses a longer lead). Because the
   record always has the flight's full length, random draws, bus hold indices, a lag fault's
   time grid and numpy's vector lanes are those of the batch run.
3. **Check.** At the end the samples sent are compared with the reference file bit for bit;
   a difference raises :class:`LiveMismatch` (a bug, not bad input).

Pipeline delay: sample ``j`` is final once the loop has flown :func:`delay_steps` steps past
its own: 1 step (0.02 s) without the vane's gust lead (e.g. the ideal chain), ``TAIL_S * 50 +
2`` = 52 steps (1.04 s) with it (the lead reaches at most ``TAIL_S`` ahead, plus the
turbulence record's interpolation neighbour, one 50 Hz step). The record is measured
:func:`batch_steps` samples at a time (:data:`MEASURE_EVERY_S` of wall clock; a measurement
is the whole batch measurement of the full-length record, about 10 ms on an idle machine)
and each sample is due two batches after it is final, so a measurement has one batch to
finish before its first sample is due.

Pacing: the clock starts at the first logged sample (trim and the settling time are flown
at full speed first); simulated second ``s`` is due at ``t0 + s / speed`` and the loop never
flies ahead of it; a sender thread sends each sample at its due time while the loop flies
and measures. When the machine cannot keep up (JSBSim, the measurement or the reader slower
than the pace), samples go out late and in order, never dropped: each one's lag (sent -
due) is measured, a warning goes out when it passes :data:`WARN_LAG_S` (at most every
:data:`WARN_EVERY_S`), and the summary (:class:`LiveSummary`) gives the lags and the number
of samples later than one sample period.
"""

from __future__ import annotations

import dataclasses
import math
import queue
import re
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..dataset import read_flight
from ..errors import ConfigError
from .airframe import load_airframe
from .campaign import FlightTask, plan, quiet_native_stdout, run_task
from .conditions import draw_flight
from .flight import LOG_RATE_HZ, effective_regime, fly, measure_flight, tail_steps
from .scenario import Scenario

#: A sample later than this (s, wall clock) is reported on the warning channel.
WARN_LAG_S = 0.1
#: At most one lag warning per this many seconds of wall clock.
WARN_EVERY_S = 5.0
#: Wall clock between two measurements of the record (paced flights), see :func:`batch_steps`.
MEASURE_EVERY_S = 0.1
#: The interpreter's thread switch interval during a live flight (s; Python's default: 5 ms).
SWITCH_INTERVAL_S = 0.001

_REF = re.compile(r"^\s*([a-z]+)\s*:\s*(\d+)\s*$")


class LiveMismatch(RuntimeError):
    """The samples sent differ from the batch flight: a bug of the live flight."""


@dataclass(frozen=True)
class FlightRef:
    """Which flight of a scenario: its split and its index within the split."""

    split: str
    index: int

    @classmethod
    def parse(cls, text: str) -> FlightRef:
        """``"validation:3"`` -> ``FlightRef("validation", 3)`` (ValueError otherwise)."""
        m = _REF.match(text)
        if m is None:
            raise ValueError(f"expected SPLIT:INDEX (e.g. validation:3), got {text!r}")
        return cls(m.group(1), int(m.group(2)))

    def __str__(self) -> str:
        return f"{self.split}:{self.index}"


def live_task(scenario: Scenario, ref: FlightRef,
              aircraft_dirs: Sequence[Path] | None = None) -> FlightTask:
    """The campaign's task for flight ``ref`` of ``scenario`` (errors name ``--live``)."""
    where = f"{scenario.source}: --live {ref}"
    spec = scenario.splits.get(ref.split)
    if spec is None:
        raise ConfigError(f"{where}: the scenario has no split {ref.split!r} (it has "
                          f"{', '.join(scenario.splits)})")
    if ref.index >= spec.flights:
        raise ConfigError(f"{where}: split {ref.split!r} has {spec.flights} flight(s), "
                          f"index 0 to {spec.flights - 1}")
    return next(t for t in plan([scenario], "", aircraft_dirs)
                if t.split == ref.split and t.index == ref.index)


def delay_steps(scenario: Scenario) -> int:
    """50 Hz steps the loop flies past a sample before that sample is final (module doc)."""
    return tail_steps(scenario) + 2 if scenario.chain.vane_gust_lead else 1


class Pacer:
    """The wall-clock schedule: simulated second ``s`` is due at ``t0 + s / speed``.

    ``speed = inf`` never waits. ``clock`` and ``sleep`` are injectable (tests).
    """

    def __init__(self, speed: float, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep):
        if not speed > 0:
            raise ValueError(f"speed must be > 0, got {speed!r}")
        self.speed, self.clock, self._sleep = speed, clock, sleep
        self.t0 = math.nan

    @property
    def paced(self) -> bool:
        return math.isfinite(self.speed)

    def start(self, sim_s: float) -> None:
        """Make simulated second ``sim_s`` due now."""
        self.t0 = self.clock() - (sim_s / self.speed if self.paced else 0.0)

    def due(self, sim_s: float) -> float:
        return self.t0 + (sim_s / self.speed if self.paced else 0.0)

    def wait(self, sim_s: float) -> None:
        """Sleep until ``sim_s`` is due (no-op when it is, or unpaced)."""
        if self.paced:
            left = self.due(sim_s) - self.clock()
            if left > 0:
                self._sleep(left)


@dataclass
class LagStats:
    """How late the samples went out (paced flights; seconds of wall clock)."""

    period_s: float
    max_s: float = 0.0
    max_at_s: float = math.nan
    #: Samples sent later than one sample period (``period_s``).
    late: int = 0
    lags_s: list[float] = dataclasses.field(default_factory=list, repr=False)

    def add(self, lag_s: float, t_s: float) -> None:
        self.lags_s.append(lag_s)
        if lag_s > self.max_s:
            self.max_s, self.max_at_s = lag_s, t_s
        if lag_s > self.period_s:
            self.late += 1

    def quantile_s(self, q: float) -> float:
        return float(np.quantile(self.lags_s, q)) if self.lags_s else math.nan


def batch_steps(speed: float, rate_hz: float = LOG_RATE_HZ) -> int:
    """Samples measured at once: :data:`MEASURE_EVERY_S` of wall clock at ``speed`` (1 s of
    flight unpaced)."""
    if not math.isfinite(speed):
        return round(rate_hz)
    return max(1, math.ceil(MEASURE_EVERY_S * rate_hz * speed - 1e-9))


class Emitter:
    """The live flight's :data:`~.flight.StepHook`: measures, paces and sends the samples.

    ``measure(raw)`` is the batch measurement of a raw record as an array (n x columns);
    ``send(line)`` takes one text line (newline included); ``warn(message)`` the lag warnings.
    Sample ``j`` is final at step ``j + delay`` (at ``last_step``, the loop's last, all are);
    the samples are measured ``batch`` at a time, when the last of them is final, and each is
    due at step ``j + delay + 2 batch - 1``: a measurement has one batch of steps to finish
    before its first sample is due. With ``threaded`` a sender thread sends each sample at its
    due time while the loop flies and measures (a measurement takes several sample periods);
    without, the loop sends them itself after each step (deterministic, for tests).
    """

    def __init__(self, measure: Callable[[dict[str, Any]], np.ndarray], n: int, n_columns: int,
                 delay: int, last_step: int, pacer: Pacer, send: Callable[[str], None],
                 warn: Callable[[str], None] = lambda _m: None, *,
                 rate_hz: float = LOG_RATE_HZ, batch: int | None = None,
                 threaded: bool = True):
        self.measure, self.n, self.delay, self.last_step = measure, n, delay, last_step
        self.pacer, self.send, self.warn, self.rate = pacer, send, warn, rate_hz
        self.batch = batch_steps(pacer.speed, rate_hz) if batch is None else batch
        #: Steps from a sample's own to the one at which it is due.
        self.send_delay = delay + 2 * self.batch - 1
        self.values = np.full((n, n_columns), np.nan)
        self.computed = self.sent = self.measurements = 0
        self.lag = LagStats(period_s=1.0 / (rate_hz * pacer.speed))
        self._last_warn = -math.inf
        self._queue: queue.SimpleQueue[int | None] | None = None
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None
        if threaded:
            self._queue = queue.SimpleQueue()
            self._thread = threading.Thread(target=self._sender, name="aoa-vs live sender",
                                            daemon=True)

    def step(self, flown: int, recorded: Callable[[], dict[str, Any]]) -> None:
        if flown == 1:
            self.pacer.start(1 / self.rate)
            if self._thread is not None:
                self._thread.start()
        if self._error is not None:
            raise self._error
        last = flown >= self.last_step
        ready = self.n if last else min(max(flown - self.delay + 1, 0), self.n)
        if ready - self.computed >= self.batch or (last and ready > self.computed):
            before = self.computed
            self._store(self.measure(recorded()), ready)
            if self._queue is not None:
                for j in range(before, ready):
                    self._queue.put(j)
        self.pacer.wait(flown / self.rate)
        if self._queue is None:  # send what is due by this step; the rest after the last
            due = flown - self.send_delay + 1 if self.pacer.paced and not last else self.n
            for j in range(self.sent, min(self.computed, max(due, 0))):
                self._deliver(j)
        elif last:
            self._queue.put(None)
            assert self._thread is not None
            self._thread.join()
            if self._error is not None:
                raise self._error

    def _store(self, values: np.ndarray, upto: int) -> None:
        self.values[self.computed:upto] = values[self.computed:upto]
        self.computed = upto
        self.measurements += 1

    def _sender(self) -> None:
        assert self._queue is not None
        try:
            while (j := self._queue.get()) is not None:
                self._deliver(j)
        except BaseException as exc:  # handed to the loop's thread, which raises it
            self._error = exc

    def _deliver(self, j: int) -> None:
        """Send sample ``j`` at its due time and account for its lag."""
        due = (j + self.send_delay) / self.rate
        self.pacer.wait(due)
        self.send(",".join(map(repr, self.values[j].tolist())) + "\n")
        self.sent = j + 1
        if not self.pacer.paced:
            return
        now = self.pacer.clock()
        lag = now - self.pacer.due(due)
        self.lag.add(lag, j / self.rate)
        if lag > WARN_LAG_S and now - self._last_warn >= WARN_EVERY_S:
            self._last_warn = now
            self.warn(f"live: sample at t = {j / self.rate:.2f} s went out {lag:.2f} s late "
                      f"(the machine does not keep up with speed {self.pacer.speed:g})")


@dataclass(frozen=True)
class LiveSummary:
    """What a live flight did (printed by ``aoa-vs generate --live``)."""

    flight_id: str
    attempt: int
    duration_s: float
    samples: int
    columns: int
    #: Simulated seconds flown past a sample before it is final (:func:`delay_steps`).
    final_s: float
    #: Simulated seconds from a sample's time to its sending (paced; wall clock: / speed).
    delay_s: float
    speed: float
    #: Wall clock from the first logged sample's time (the clock's start) to the last sent.
    wall_s: float
    #: What that takes by the schedule: (duration + delay) / speed.
    due_s: float
    lag: LagStats
    measurements: int
    fault: dict[str, Any] | None


def fly_live(task: FlightTask, send: Callable[[str], None], *, speed: float = 1.0,
             warn: Callable[[str], None] = lambda _m: None,
             clock: Callable[[], float] = time.monotonic,
             sleep: Callable[[float], None] = time.sleep,
             before: Callable[[FlightTask, dict[str, Any]], None] | None = None,
             threaded: bool = True) -> LiveSummary:
    """Fly ``task`` live (module docstring): the header, then each sample through ``send``.

    ``before(task, meta_extra)`` is called after the pre-flight, before the header is sent.
    ``threaded=False`` sends from the flight loop itself (:class:`Emitter`; tests with an
    injected ``clock`` and ``sleep``).
    JSBSim's chatter on stdout is silenced while it flies (file descriptor 1 goes to the null
    device), so a ``send`` that writes to stdout must hold its own duplicate of it.
    """
    with tempfile.TemporaryDirectory(prefix="aoa-vs-live-") as tmp:
        pre = dataclasses.replace(task, root=tmp)
        run_task(pre)
        reference = read_flight(pre.path)
    extra = reference.meta.extra
    if before is not None:
        before(task, extra)
    sc = task.scenario
    af = load_airframe(task.airframe_file or sc.aircraft)
    draw = draw_flight(sc, effective_regime(af, sc), task.split, task.index, extra["attempt"])
    arm, natural_hz = extra["vane_arm_ft"], extra["chain"].get("natural_hz")
    columns = list(reference.data.columns)

    def measure(raw: dict[str, Any]) -> np.ndarray:
        frame, _ = measure_flight(sc, af, draw, task.flight_id, {"raw": raw, "trim": {}},
                                  vane_arm_ft=arm, vane_natural_hz=natural_hz)
        return _values(frame, columns)

    delay, n = delay_steps(sc), len(reference.data)
    pacer = Pacer(speed, clock, sleep)
    emitter = Emitter(measure, n, len(columns), delay, n + tail_steps(sc), pacer, send, warn,
                      threaded=threaded)
    send(",".join(columns) + "\n")
    # The sender thread waits for the interpreter lock while the loop measures: switch often.
    interval = sys.getswitchinterval()
    sys.setswitchinterval(min(interval, SWITCH_INTERVAL_S))
    try:
        with quiet_native_stdout():
            res = fly(sc, af, draw, task.duration_s, task.flight_id, on_step=emitter.step)
    finally:
        sys.setswitchinterval(interval)
    if not res.ok or res.frame is None:
        raise LiveMismatch(f"{task.flight_id}: the live flight of attempt {draw.attempt} was "
                           f"rejected ({res.reason}) where the pre-flight was not")
    if emitter.sent != n:
        raise LiveMismatch(f"{task.flight_id}: the loop ended after {emitter.sent} of {n} "
                           "samples were sent")
    _check(_values(res.frame, columns), reference.data, task.flight_id)
    _check(emitter.values, reference.data, task.flight_id)
    last_due = (len(reference.data) - 1 + emitter.send_delay) / LOG_RATE_HZ
    return LiveSummary(
        flight_id=task.flight_id, attempt=int(extra["attempt"]), duration_s=task.duration_s,
        samples=emitter.sent, columns=len(columns), final_s=delay / LOG_RATE_HZ,
        delay_s=emitter.send_delay / LOG_RATE_HZ, speed=speed,
        wall_s=clock() - pacer.due(0.0), due_s=last_due / speed, lag=emitter.lag,
        measurements=emitter.measurements, fault=extra.get("faults"))


def _values(frame: pd.DataFrame, columns: list[str]) -> np.ndarray:
    if list(frame.columns) != columns:
        raise LiveMismatch("the live flight's columns differ from the batch flight's")
    return frame.to_numpy(dtype=float)


def _check(sent: np.ndarray, reference: pd.DataFrame, flight_id: str) -> None:
    ref = reference.to_numpy(dtype=float)
    diff = sent.view(np.int64) != ref.view(np.int64)
    if diff.any():
        j, c = np.argwhere(diff)[0]
        raise LiveMismatch(f"{flight_id}: sample {j} ({reference.columns[c]}) sent as "
                           f"{float(sent[j, c])!r}, the batch flight has {float(ref[j, c])!r}")
