"""Nothing happens at import: ``ffjax.baselines`` reads no file (vehicle parameters load on first use)."""
from __future__ import annotations

import subprocess
import sys

SCRIPT = """
import builtins, io
import numpy, commonroad.scenario.state, commonroad_dc.pycrcc, vehiclemodels.parameters_vehicle2
import ffjax.world, ffjax.planner, ffjax.predict
def refuse(*args, **kwargs):
    raise RuntimeError(f"file opened at import: {args}")
builtins.open = io.open = refuse
import ffjax.baselines
"""


def test_import_reads_no_file(tmp_path):
    result = subprocess.run([sys.executable, "-c", SCRIPT], cwd=tmp_path, capture_output=True, text=True,
                            env={"JAX_PLATFORMS": "cpu", "PATH": ""}, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
