"""The library's rule: importing minigps or any algorithm module loads no third-party package but NumPy."""
import json
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
MODULES = ["minigps"] + sorted(
    f"minigps.{p.stem}" for p in (ROOT / "minigps").glob("*.py") if p.stem != "__init__")

# NumPy itself (with the submodules minigps uses) is loaded first, so that what NumPy brings along
# (its Cython runtime, for instance) is not counted against minigps.
PROBE = """
import json, sys
import numpy, numpy.linalg, numpy.random
before = set(sys.modules)
import {module}
loaded = sorted({{m.split('.')[0] for m in set(sys.modules) - before}})
print(json.dumps(loaded))
"""


@pytest.mark.parametrize("module", MODULES)
def test_module_loads_only_numpy(module):
    out = subprocess.run([sys.executable, "-c", PROBE.format(module=module)], capture_output=True,
                         text=True, check=True, cwd=ROOT)
    stdlib = set(sys.stdlib_module_names) | {"_distutils_hack"}
    third_party = [m for m in json.loads(out.stdout) if m not in stdlib and m not in ("numpy", "minigps")]
    assert third_party == [], f"importing {module} loaded {third_party}"


def test_every_algorithm_module_is_probed():
    assert len(MODULES) >= 10
