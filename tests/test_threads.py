import pytest
from threadpoolctl import threadpool_info

from aoa_vs.errors import ConfigError
from aoa_vs.threads import ENV_VAR, blas_threads, requested_threads


def _blas_threads():
    return {lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"}


def test_kernels_run_single_threaded_inside_and_the_setting_comes_back():
    before = _blas_threads()
    with blas_threads(1):
        assert _blas_threads() == {1}
        with blas_threads(1):  # nested (a flight's reduction inside the fit): no change
            assert _blas_threads() == {1}
        assert _blas_threads() == {1}
    assert _blas_threads() == before
    with blas_threads(None):  # "default": the library's own setting
        assert _blas_threads() == before


def test_requested_threads_reads_the_environment(monkeypatch):
    monkeypatch.delenv(ENV_VAR, raising=False)
    assert requested_threads() == 1
    monkeypatch.setenv(ENV_VAR, "2")
    assert requested_threads() == 2
    assert requested_threads(4) == 4  # an explicit value wins
    monkeypatch.setenv(ENV_VAR, "0")
    with pytest.raises(ConfigError, match=ENV_VAR):
        requested_threads()


def test_freed_arrays_are_kept_for_reuse_on_glibc():
    import platform
    import sys

    from aoa_vs.threads import reuse_freed_memory

    glibc = sys.platform.startswith("linux") and platform.libc_ver()[0] == "glibc"
    assert reuse_freed_memory() is glibc
    assert reuse_freed_memory() is glibc  # once per process, idempotent
