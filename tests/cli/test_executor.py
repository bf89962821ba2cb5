"""The commands' shared ``--jobs``/``--dask`` executor (aoa_vs/cli/executor.py)."""

from __future__ import annotations

import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor

import pytest

from aoa_vs.cli.executor import flight_executor


def test_one_job_is_this_process_and_more_a_pool():
    with flight_executor(1, None) as ex:
        assert ex is None
    with flight_executor(2, None) as ex:
        assert isinstance(ex, ProcessPoolExecutor)
        assert list(ex.map(pow, [2, 3], [3, 2])) == [8, 9]


@pytest.mark.parametrize("address", ["nonsense", "inproc://192.0.2.1/1/1"])
def test_bad_dask_address_is_a_config_error(address):
    pytest.importorskip("distributed")
    # in a process of its own: a Client that failed to start leaves distributed's shared
    # event loop unusable for the other tests of this process
    code = ("from aoa_vs.cli.executor import dask_client\n"
            "from aoa_vs.errors import ConfigError\n"
            "try:\n"
            f"    dask_client({address!r})\n"
            "except ConfigError as exc:\n"
            "    print(exc)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().startswith(f"--dask {address}: not a scheduler address")


def test_dask_executor_maps_on_the_cluster(dask_cluster):
    with dask_cluster(1) as cluster:
        with flight_executor(1, cluster.scheduler_address) as ex:
            assert list(ex.map(pow, [2, 3], [3, 2])) == [8, 9]
