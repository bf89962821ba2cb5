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


def test_flight_map_keeps_order_and_stops_at_the_shortest():
    from aoa_vs.threads import flight_map

    with flight_map(2) as fmap:
        assert list(fmap(lambda x, y: x * y, range(50), range(40))) == [x * x for x in range(40)]
    with flight_map(1) as fmap:
        assert fmap is map


def test_flight_map_holds_few_flights_however_many_there_are():
    import threading

    from aoa_vs.threads import flight_map

    started, lock = [0], threading.Lock()

    def work(x):
        with lock:
            started[0] += 1
        return x

    with flight_map(2) as fmap:
        it = fmap(work, range(1000))
        assert next(it) == 0
        assert started[0] <= 2 * 2 + 1  # a bounded look-ahead, not 1000 submitted flights
        assert list(it) == list(range(1, 1000))


def test_flight_map_raises_a_flights_error_and_cancels_the_rest():
    from aoa_vs.threads import flight_map

    done = []

    def work(x):
        if x == 3:
            raise ValueError("flight 3 is bad")
        done.append(x)
        return x

    with flight_map(2) as fmap, pytest.raises(ValueError, match="flight 3"):
        list(fmap(work, range(500)))
    assert len(done) < 20
    with pytest.raises(ConfigError, match="positive"), flight_map(0):
        pass


def test_flight_threads_run_under_the_limit_of_the_map_without_asking_again(monkeypatch):
    from aoa_vs import threads

    with blas_threads(1), threads.flight_map(2) as fmap:
        calls = []
        monkeypatch.setattr(threads, "_controller",
                            lambda: calls.append(1) or pytest.fail("limit asked again"))

        def inside(_):
            with blas_threads(1):  # a flight's own block: already in force, costs nothing
                return _blas_threads()

        assert list(fmap(inside, range(6))) == [{1}] * 6
        assert calls == []
