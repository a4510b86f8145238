"""Hostile serialised FMU states are refused with one log line, on a 64 KiB thread stack
(musl's default is 128 KiB): 100 000 nested JSON arrays in the Python part (sizes
consistent; json.loads would recurse once per level: before the depth check the FMUs
crashed with a segmentation fault there), and a header whose time is NaN (accepted before,
after which any doStep time point passed the "steps follow each other" check). The instance
steps on from a valid state afterwards. Each FMU in a fresh interpreter
(``tests/hostile_state_worker.py``), FMI 2.0 and 3.0."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
STACK_KB = 64
FMUS = ("AUVController", "AUVPlant", "ReferenceTrajectory", "NavigationSensors")


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("name", FMUS)
def test_hostile_states_are_refused_on_a_small_stack(fmus, name, fmi):
    path = fmus[name] if fmi == 2 else fmus[name].parent / "fmi3" / fmus[name].name
    r = subprocess.run([sys.executable, str(HERE / "hostile_state_worker.py"), str(path),
                        str(fmi), str(STACK_KB)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, (r.returncode, r.stdout[-2000:], r.stderr[-2000:])
    lines = r.stdout.strip().splitlines()
    out = json.loads(lines[-1])
    ERROR = 3
    assert out["deep"] == {"deserialize": 0, "set": ERROR}            # the blob is well formed
    assert out["nan_time"] == {"deserialize": ERROR, "set": None}
    assert out["good"] == {"deserialize": 0, "set": 0} and out["step_after"] == 0
    log = "\n".join(lines[:-1])
    assert log.count("nested 100000 deep") == 1, log[-2000:]
    assert log.count("corrupted (time -nan") + log.count("corrupted (time nan") == 1, log[-2000:]
    assert "Traceback" not in log and "RecursionError" not in log
