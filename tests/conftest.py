"""Suite-wide test settings.

Hypothesis' per-example deadline (200 ms by default) measures wall time, which on a shared or
loaded machine says nothing about the code: the suite asserts behaviour, never speed
(benchmarks/ print timings), so the deadline is off for every property test.

The pytest process ends with pytest's own exit status, without the interpreter's
finalization: once, a clean clone's `make test` (every test passed, numba's cache cold, so
every kernel compiled in that process) ended in a segmentation fault inside
``libllvmlite.so`` after pytest had reported (the kernel log's entry named it), and make
failed although the suite had passed. LLVM's objects being torn down at exit is where such
crashes are known to come from (numba/llvmlite's LLVM 20 notes list one); the suite's
results are final by then, so the process leaves through ``os._exit`` with them.
"""

import os
import sys

import pytest
from hypothesis import settings

settings.register_profile("mppidock", deadline=None)
settings.load_profile("mppidock")

_SESSION = []  # the session whose exit status the process ends with


def pytest_sessionfinish(session):
    _SESSION.append(session)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    if not _SESSION:
        return
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(int(_SESSION[-1].exitstatus))
