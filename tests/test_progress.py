"""Progress bars: drawn on a terminal, silent in a pipe or with --quiet."""

from __future__ import annotations

import io
import os
import pty
import re
import subprocess
import sys

from aoa_vs import progress


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_bar_draws_on_a_terminal_only(monkeypatch):
    tty = _Tty()
    monkeypatch.setattr(sys, "stderr", tty)
    with progress.bar(3, "work") as tick:
        for _ in range(3):
            tick()
        tick.say("a stage message")
    text = tty.getvalue()
    assert "work" in text and "3/3" in text and "a stage message" in text
    with progress.bar(3, "work", quiet=True) as tick:
        tick()
        tick.say("hidden")
    assert "hidden" not in tty.getvalue()[len(text):]
    pipe = io.StringIO()  # not a terminal: messages only, no bar
    monkeypatch.setattr(sys, "stderr", pipe)
    with progress.bar(3, "work") as tick:
        tick()
        tick.say("plain message")
    assert pipe.getvalue() == "plain message\n"


SCENARIO = ('aircraft = "rj90"\nregime = "landing"\nseed = 3\n'
            "[splits.validation]\nflights = 2\nduration_s = 2.0\n"
            '[conditions]\nkcas = [125.0, 130.0]\n[turbulence]\nlevel = "light"\n')


def _generate(tmp_path, name: str, stderr_tty: bool, *extra: str) -> str:
    scen = tmp_path / "s.toml"
    scen.write_text(SCENARIO)
    argv = [sys.executable, "-m", "aoa_vs", "generate", str(scen), "--out",
            str(tmp_path / name), "--jobs", "1", *extra]
    if not stderr_tty:
        return subprocess.run(argv, capture_output=True, text=True, check=True).stderr
    leader, follower = pty.openpty()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=follower)
    os.close(follower)
    chunks = []
    while True:
        try:
            data = os.read(leader, 4096)
        except OSError:  # the follower side closed: the process is done writing
            break
        if not data:
            break
        chunks.append(data)
    os.close(leader)
    assert proc.wait() == 0
    return b"".join(chunks).decode(errors="replace")


def test_generate_shows_a_bar_on_a_terminal_and_none_in_a_pipe(tmp_path):
    bar = re.compile(r"generate: +\d+%\|.*\| [0-2]/2 ")  # tqdm redraws at its own pace
    on_tty = _generate(tmp_path, "a", True)
    assert bar.search(on_tty), on_tty
    in_pipe = _generate(tmp_path, "b", False)
    assert not bar.search(in_pipe) and "generating 2 flight(s)" in in_pipe
    quiet_tty = _generate(tmp_path, "c", True, "--quiet")
    assert not bar.search(quiet_tty) and "generating" not in quiet_tty
