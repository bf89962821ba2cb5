"""The runtime is importable where the fitting stack is not: no pandas."""

import subprocess
import sys


def test_runtime_and_export_do_not_import_pandas():
    code = ("import sys; import aoa_vs.runtime, aoa_vs.runtime.stream, aoa_vs.export; "
            "print('pandas' in sys.modules, 'pyarrow' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["False", "False"]
