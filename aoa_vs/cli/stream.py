"""``aoa-vs stream MODEL.json [--monitor monitor.json]``: the on-board runtime on a live stream.

Samples arrive as CSV lines on stdin (a header line first, ``time_s`` first) or as UDP
datagrams (``--udp PORT``: JSBSim's ``<output type="SOCKET" protocol="UDP">``, whose
``<LABELS>`` datagram names the columns, or any source sending such lines). One output line
per sample goes to stdout as soon as it is computed. A model file with a ``calibration``
entry is calibrated in flight (``alpha_vs_cal_deg`` and the calibration's state columns;
``--no-calibration`` leaves it out); the freeze and its outcome are reported on stderr.
"""

from __future__ import annotations

import sys

import click

from .export import runtime_inputs


@click.command("stream")
@runtime_inputs("run the vane monitor on the estimate.")
@click.option("--udp", "udp", type=click.IntRange(0, 65535), default=None,
              help="Listen for UDP datagrams on this port instead of reading stdin (0: any "
                   "free port, printed on stderr).")
@click.option("--host", default="127.0.0.1", show_default=True,
              help="Address to listen on with --udp.")
@click.option("--columns", default=None,
              help="Comma-separated column names of a stream without a header line.")
@click.option("--initial-column", default=None,
              help="Column that starts the output feedback of an n_y > 0 model during "
                   "warm-up [default: the model's target].")
@click.option("--idle-timeout", type=click.FloatRange(min=0, min_open=True), default=None,
              help="With --udp: stop after this many seconds without a datagram.")
@click.option("--max-samples", type=click.IntRange(min=0), default=None,
              help="Stop after this many samples.")
@click.option("--calibration/--no-calibration", "calibrate", default=True, show_default=True,
              help="Apply the model file's in-flight calibration, when it has one.")
def stream(model, monitor, envelope, udp, host, columns, initial_column, idle_timeout,
           max_samples, calibrate) -> None:
    """Estimate the AoA (and monitor the vane) sample by sample from a live stream."""
    from ..runtime import OnboardSensor
    from ..runtime.stream import LineParser, run_lines

    opts = {} if initial_column is None else {"initial_column": initial_column}
    onboard = OnboardSensor.from_files(model, monitor, envelope=envelope, calibrate=calibrate,
                                       **opts)
    names = None if columns is None else [c.strip() for c in columns.split(",")]
    source = "stdin" if udp is None else f"UDP {host}:{udp}"
    parser = LineParser(onboard.columns, names, source)

    cal = onboard.calibration
    said = [False]

    def write(text: str) -> None:
        sys.stdout.write(text)
        sys.stdout.flush()
        if cal is not None and cal.frozen is not None and not said[0]:
            said[0] = True
            click.echo(f"aoa-vs stream: {calibration_note(cal.frozen)}", err=True)

    if udp is None:
        lines = iter(sys.stdin.readline, "")
    else:
        lines = _udp_lines(host, udp, idle_timeout)
    n = run_lines(onboard, lines, write, parser, max_samples)
    notes = []
    if parser.lines_before_header:
        notes.append(f"{parser.lines_before_header} line(s) before the header ignored")
    if parser.bad_lines:
        notes.append(f"{parser.bad_lines} unreadable line(s) fed as invalid samples")
    click.echo(f"aoa-vs stream: {n} sample(s){'; ' + '; '.join(notes) if notes else ''}",
               err=True)


def calibration_note(st) -> str:
    """One line on a frozen calibration (:class:`aoa_vs.runtime.calibration.CalibrationState`)."""
    head = f"calibration {st.status} at t={st.time_s:.2f} s ({st.frozen_by})"
    if st.reason:
        return f"{head}: {st.reason}"
    flag = (f"; WEIGHT CHECK: entered weight off by {100 * st.weight_flag_error:+.1f} % "
            f"(flagged at t={st.weight_flag_time_s:.2f} s)" if st.weight_flag else "")
    return (f"{head}: weight error {100 * st.weight_error:+.2f} % "
            f"(+- {100 * st.weight_error_std:.2f}); alpha_vs_cal_deg = alpha_vs_deg "
            f"- ({st.correction_scale:.5f} dalpha_vs_dlnw_deg + {st.correction_deg:.4f} deg)"
            f"{flag}")


def _udp_lines(host: str, port: int, idle_timeout: float | None):
    """Lines of the datagrams arriving on ``host:port`` (several lines per datagram allowed)."""
    import socket

    from ..errors import DataError

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        raise DataError(f"cannot listen on UDP {host}:{port} ({exc.strerror})") from None
    click.echo(f"aoa-vs stream: listening on UDP {host}:{sock.getsockname()[1]}", err=True)
    sock.settimeout(idle_timeout)
    try:
        while True:
            try:
                data = sock.recv(65535)
            except TimeoutError:
                return
            yield from data.decode("ascii", errors="replace").splitlines()
    finally:
        sock.close()
