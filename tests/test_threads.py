import threading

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


@pytest.fixture
def blas_pool_of_two():
    """A known setting before the blocks (2 BLAS threads) on which no thread keeps a claim
    (threadpoolctl lets only the thread that set OpenBLAS set it again until it lets go)."""
    from threadpoolctl import ThreadpoolController

    from aoa_vs.threads import _release_blas_control

    limiter = ThreadpoolController().limit(limits=2, user_api="blas")
    _release_blas_control()
    try:
        if _blas_threads() != {2}:
            pytest.skip("the BLAS library's threads cannot be set here")
        yield
    finally:
        limiter.restore_original_limits()
        _release_blas_control()


def _in_threads(*fns):
    """Run each function on its own thread at once; their results (or the first error)."""
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(len(fns)) as pool:
        futures = [pool.submit(f) for f in fns]
        return [f.result(timeout=30) for f in futures]


def _wait(event):
    assert event.wait(10), "the other thread did not get there"


def test_a_block_ending_in_one_thread_keeps_the_limit_of_another_threads_block(
        blas_pool_of_two, monkeypatch):
    # an in-process Dask cluster's two workers, each reducing a flight under blas_threads(1):
    # A's block ending restored the 2-thread pool under B's sums (1e-15 apart, now and then)
    from aoa_vs import threads

    controller, calls = threads._controller, []
    monkeypatch.setattr(threads, "_controller", lambda: calls.append(1) or controller())
    a_in, b_in, a_out = threading.Event(), threading.Event(), threading.Event()

    def a():
        with blas_threads(1):
            a_in.set()
            _wait(b_in)
        a_out.set()

    def b():
        _wait(a_in)
        with blas_threads(1):
            b_in.set()
            _wait(a_out)
            return _blas_threads()  # A has left: B's block is still in force

    assert _in_threads(a, b)[1] == {1}
    assert _blas_threads() == {2}  # the last block of the process ended: the original is back
    assert calls == [1]  # set once for both blocks; the original restored by the first's limiter


def test_threads_asking_for_different_limits_get_the_smallest(blas_pool_of_two):
    a_in, b_in, a_saw, b_out = (threading.Event() for _ in range(4))

    def a():
        with blas_threads(3):
            seen = [_blas_threads()]
            a_in.set()
            _wait(b_in)
            seen.append(_blas_threads())  # B's 1 in force: a limit is a maximum for every thread
            a_saw.set()
            _wait(b_out)
            seen.append(_blas_threads())  # B has left: A's own limit again
        return seen

    def b():
        _wait(a_in)
        with blas_threads(1):
            b_in.set()
            _wait(a_saw)
            inside = _blas_threads()
        b_out.set()
        return inside

    assert _in_threads(a, b) == [[{3}, {1}, {3}], {1}]
    assert _blas_threads() == {2}
    with blas_threads(1), blas_threads(3):  # one thread alone: its innermost block's limit
        assert _blas_threads() == {3}
    assert _blas_threads() == {2}
