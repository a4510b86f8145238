"""Shared fixtures: the built FMUs (rebuilt when a source is newer)."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "build"
FMU_NAMES = ("AUVController", "AUVPlant", "ReferenceTrajectory")


def _sources():
    yield ROOT / "build_fmu.py"
    yield from (ROOT / "harness" / f for f in ("osp.py", "ssp.py", "refresults.py", "cases.py",
                                               "master.py"))
    for folder in (ROOT / "fmu_src", ROOT / "plant"):
        yield from (p for p in folder.rglob("*") if p.suffix in (".py", ".html", ".c", ".h"))


@pytest.fixture(scope="session")
def fmus():
    """Paths of the three FMUs as built from the current sources."""
    paths = {n: BUILD / f"{n}.fmu" for n in FMU_NAMES}
    newest = max(p.stat().st_mtime for p in _sources() if p.exists())
    if any(not p.exists() or p.stat().st_mtime < newest for p in paths.values()):
        subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--out", str(BUILD)],
                       check=True, cwd=ROOT)
    return paths
