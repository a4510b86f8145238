"""Precompiled bytecode of an FMU's Python code: ``resources/python/**/__pycache__/``.

Importing the bundle from source compiles every module on every load of the FMU (it
is extracted afresh each time): about a tenth of a second for the controller. The
build therefore ships, next to each module, its bytecode for every CPython of the
supported range found on the build machine (the build's own interpreter always;
others from pyenv or ``python3.X`` on ``PATH``), as the interpreter itself would cache
it (``__pycache__/<module>.cpython-3XY.pyc``, see :pep:`3147`), so the import machinery
finds it without any change to the loader.

The files are *checked hash-based* pycs (:pep:`552`): the interpreter hashes the
source it imports and uses the bytecode only when the hash matches, so a pyc can never
run other code than the source next to it. An interpreter without a matching pyc
(another version, another magic number, ``-O``) compiles the source as before. The
pycs are made deterministic (a fresh interpreter per version, ``PYTHONHASHSEED=0``,
no timestamps, the file name inside each is its path in the FMU): the same sources give
the same bytes. They are derived from the sources and verified against them at every
import, so they are not part of the GUID (:func:`fmubuild.bundle.guid`), which stays a
hash of the sources: the GUID does not depend on which interpreters the build machine
has.
"""
import glob
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from .specs import PYTHON_RANGE, BuildError

__all__ = ["interpreters", "bytecode_files"]

#: Run in each interpreter: compile the ``.py`` files listed on stdin (JSON: the
#: folder, and each file's path in it and in the FMU, the name its code objects carry)
#: into checked hash-based pycs next to them, and print the cache tag.
_COMPILE = r"""
import json, py_compile, sys
job = json.load(sys.stdin)
for rel, name in job["files"]:
    py_compile.compile(job["root"] + "/" + rel, dfile=name, doraise=True, optimize=0,
                       invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH)
print(sys.implementation.cache_tag)
"""


def _version_of(exe):
    try:
        r = subprocess.run([exe, "-I", "-c", "import sys; print(sys.implementation.name, "
                            "*sys.version_info[:2])"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.SubprocessError):
        return None
    parts = r.stdout.split()
    if r.returncode != 0 or len(parts) != 3 or parts[0] != "cpython":
        return None
    return int(parts[1]), int(parts[2])


def interpreters():
    """``{(3, minor): executable}``: the build's interpreter and, for each other minor
    version of :data:`fmubuild.specs.PYTHON_RANGE`, a CPython found under pyenv's root
    (``pyenv root``, else ``~/.pyenv``; the newest final release of that minor version)
    or as ``python3.X`` on ``PATH``. ``AUV_FMU_PYC=build`` ships the build's only."""
    found = {tuple(sys.version_info[:2]): sys.executable}
    if os.environ.get("AUV_FMU_PYC", "all") == "build":
        return found
    roots = []
    try:
        roots.append(subprocess.run(["pyenv", "root"], capture_output=True, text=True,
                                    timeout=30).stdout.strip())
    except (OSError, subprocess.SubprocessError):
        pass
    roots.append(os.path.expanduser("~/.pyenv"))
    for minor in range(PYTHON_RANGE[0][1], PYTHON_RANGE[1][1] + 1):
        if (3, minor) in found:
            continue
        candidates = []
        for root in dict.fromkeys(filter(None, roots)):
            paths = glob.glob(os.path.join(root, "versions", f"3.{minor}.*", "bin",
                                           f"python3.{minor}"))
            final = [p for p in paths if Path(p).parents[1].name.split(".")[-1].isdigit()]
            candidates += sorted(final, key=lambda p: int(Path(p).parents[1].name.split(".")[-1]))[::-1]
        on_path = shutil.which(f"python3.{minor}")
        if on_path:
            candidates.append(on_path)
        for exe in candidates:
            if _version_of(exe) == (3, minor):
                found[(3, minor)] = exe
                break
    return dict(sorted(found.items()))


def bytecode_files(file_sets, pythons=None):
    """For each ``{path in the FMU: source bytes}`` of ``file_sets`` (as
    :func:`fmubuild.bundle.bundle_files` gives), ``{path of a pyc in the FMU: bytes}``
    of its ``.py`` files for every interpreter of ``pythons`` (default
    :func:`interpreters`). One process per interpreter compiles all sets."""
    pythons = interpreters() if pythons is None else pythons
    out = [{} for _ in file_sets]
    with tempfile.TemporaryDirectory(prefix="auvfmu_pyc_") as tmp:
        jobs = []
        for i, files in enumerate(file_sets):
            for name, data in files.items():
                if name.endswith(".py"):
                    path = Path(tmp, str(i), name)
                    path.parent.mkdir(parents=True, exist_ok=True)
                    path.write_bytes(data)
                    jobs.append((i, name))
        rels = [f"{i}/{name}" for i, name in jobs]
        env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
        env["PYTHONHASHSEED"] = "0"    # set and frozenset constants in a fixed order
        for version, exe in pythons.items():
            # no site (-S -s): the standard library only; not -I, which would ignore the seed
            r = subprocess.run([exe, "-S", "-s", "-c", _COMPILE], input=json.dumps(
                {"root": tmp, "files": [[rel, name] for rel, (_, name) in zip(rels, jobs)]}),
                capture_output=True, text=True, env=env, timeout=600)
            if r.returncode != 0:
                raise BuildError(f"compiling the bundles' bytecode with {exe} (CPython "
                                 f"{version[0]}.{version[1]}) failed:\n{r.stderr}")
            tag = r.stdout.strip()
            for (i, name), rel in zip(jobs, rels):
                src = Path(tmp, rel)
                pyc = src.parent / "__pycache__" / f"{src.stem}.{tag}.pyc"
                target = f"{Path(name).parent.as_posix()}/__pycache__/{pyc.name}"
                out[i][target] = pyc.read_bytes()
    return out
