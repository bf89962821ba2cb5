import os
import stat

import pytest

from aoa_vs.fileio import atomic_path, staged_directory, write_text_atomic


def test_atomic_write_leaves_old_file_on_failure(tmp_path):
    target = tmp_path / "out.txt"
    write_text_atomic(target, "old")
    with pytest.raises(RuntimeError, match="killed"), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("killed")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_outputs_follow_the_umask_not_private(tmp_path):
    old = os.umask(0o022)
    try:
        write_text_atomic(tmp_path / "a.txt", "x")
        with staged_directory(tmp_path / "report") as d:
            (d / "f").write_text("y")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "report").stat().st_mode) == 0o755


def test_staged_directory_replaces_only_when_complete(tmp_path):
    target = tmp_path / "report"
    with staged_directory(target) as d:
        (d / "v1").write_text("1")
    with pytest.raises(ValueError, match="half-written"), staged_directory(target) as d:
        (d / "v2").write_text("2")
        raise ValueError("half-written")
    assert [p.name for p in target.iterdir()] == ["v1"]
    with staged_directory(target) as d:
        (d / "v3").write_text("3")
    assert [p.name for p in target.iterdir()] == ["v3"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]
