"""Hostile-host property tests: random sequences of valid and invalid FMI 2.0
calls against each FMU, through fmpy's raw ``fmi2*`` ctypes functions, and the
same cases as FMI 3.0 calls against each FMI 3.0 FMU (raw ``fmi3*`` functions), each
batch of cases in a fresh subprocess (see ``tests/hostile_host.py`` for the
calls, the checks and the oracle ``tests/fmi_oracle.py``).

Every call's status must be the oracle's, every non-OK status must come with
a log message, values read back must be the values set, and the subprocess
must exit 0 in time (no crash, abort or hang).

The default suite runs ``HOSTILE_EXAMPLES`` (default 4) hypothesis examples of
``HOSTILE_BATCH`` (default 20) cases per FMU, derandomized and without an
example database, so CI is deterministic. Longer runs: raise the env vars, or
``python tests/hostile_host.py --cases 2000``.
"""
import os

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import fmi_oracle as fo
import hostile_host as hh

EXAMPLES = int(os.environ.get("HOSTILE_EXAMPLES", "4"))
BATCH = int(os.environ.get("HOSTILE_BATCH", "20"))


@pytest.fixture(scope="module")
def specs(fmus, fmus3):
    return {(n, fmi): fo.read_spec(paths[n]) for fmi, paths in ((2, fmus), (3, fmus3))
            for n in hh.FMU_NAMES}


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("name", hh.FMU_NAMES)
def test_hostile_host(name, fmi, fmus, fmus3, specs):
    spec = specs[name, fmi]
    assert spec.fmi == fmi
    fmus = fmus if fmi == 2 else fmus3
    seen, calls = set(), set()

    @settings(max_examples=EXAMPLES, derandomize=True, database=None, deadline=None,
              suppress_health_check=list(HealthCheck))
    @given(st.lists(hh.case_strategy(), min_size=BATCH, max_size=BATCH))
    def check(cases):
        results = hh.run_batch(fmus, name, cases, spec)
        for case, (outcome, msg, statuses) in zip(cases, results):
            seen.update(s for _, s in statuses)
            calls.update(statuses)
            assert outcome == "pass", f"{name}: {outcome}: {msg}\ncase: {case!r}"

    check()
    # the examples must reach past argument checking: every kind of status occurs
    required = {"ok", "null", fo.OK, fo.ERROR, fo.DISCARD}
    if fmi == 3 and name == "ReferenceTrajectory":
        # its only fmi2Discard is of the status functions, which FMI 3.0 does not have:
        # the trajectory takes every step (no inputs; its one parameter is fixed)
        required.discard(fo.DISCARD)
    assert required <= seen, seen
    # String calls reach the model: the waypoints string set and read back, and refused
    # (tests/test_paths.py checks the refusals of bad strings at initialisation)
    if name == "ReferenceTrajectory":
        assert {("setString", fo.OK), ("getString", fo.OK), ("setString", fo.ERROR),
                ("getString", fo.ERROR)} <= calls, sorted(calls, key=str)
    if name == "AUVController":         # Levant's condition (24) after a tunable change
        assert fo.WARNING in seen, seen
