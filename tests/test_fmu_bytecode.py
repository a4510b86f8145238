"""The bytecode the FMUs ship (``fmubuild.bytecode``): checked hash-based pycs of each
bundle module, used by the import machinery instead of compiling the source, refused
when the source differs, deterministic, and outside the GUID."""
import importlib.util
import json
import subprocess
import sys
import zipfile

import pytest

from fmubuild.bytecode import bytecode_files, interpreters

NAMES = ("AUVController", "AUVPlant", "ReferenceTrajectory", "NavigationSensors")
TAG = sys.implementation.cache_tag


def _pyc_of(source_name):
    folder, _, file = source_name.rpartition("/")
    return f"{folder}/__pycache__/{file[:-3]}.{TAG}.pyc"


@pytest.mark.parametrize("name", NAMES)
def test_each_module_has_a_checked_pyc_of_its_source(fmus, fmus3, name):
    """Read with the interpreter's own definitions (PEP 552 header: magic, flags = checked
    hash, SipHash of the source), not with the build's code."""
    for fmu in (fmus[name], fmus3[name]):
        with zipfile.ZipFile(fmu) as z:
            sources = [n for n in z.namelist() if n.startswith("resources/python/")
                       and n.endswith(".py")]
            assert len(sources) >= 4
            for src in sources:
                pyc = z.read(_pyc_of(src))
                assert pyc[:4] == importlib.util.MAGIC_NUMBER, src
                assert int.from_bytes(pyc[4:8], "little") == 0b11, src     # hash-based, checked
                assert pyc[8:16] == importlib.util.source_hash(z.read(src)), src


_IMPORT = r"""
import importlib._bootstrap_external as ext, importlib.util, json, sys
compiled = []
original = ext.SourceLoader.source_to_code
def source_to_code(self, data, path, *a, **k):
    compiled.append(path)
    return original(self, data, path, *a, **k)
ext.SourceLoader.source_to_code = source_to_code
path = sys.argv[1]
spec = importlib.util.spec_from_file_location("_probe_bundle", path + "/__init__.py",
                                              submodule_search_locations=[path])
mod = importlib.util.module_from_spec(spec)
sys.modules["_probe_bundle"] = mod
spec.loader.exec_module(mod)
print(json.dumps({"compiled": compiled, "marker": getattr(sys, "_probe_marker", None),
                  "modules": sorted(k for k in sys.modules if k.startswith("_probe_bundle"))}))
"""


def _import_bundle(folder):
    r = subprocess.run([sys.executable, "-B", "-c", _IMPORT, str(folder)], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_the_bundle_imports_from_its_bytecode_and_refuses_a_stale_one(fmus, tmp_path):
    """Extracted as a host does, the controller's bundle imports under its package name
    without compiling a module; after one source is edited, that module (and only it) is
    compiled from the edited source, its pyc refused."""
    with zipfile.ZipFile(fmus["AUVController"]) as z:
        z.extractall(tmp_path, [n for n in z.namelist() if n.startswith("resources/python/")])
    folder = tmp_path / "resources" / "python"
    got = _import_bundle(folder)
    assert got["compiled"] == [], got["compiled"]
    assert "_probe_bundle.auvctl.controller" in got["modules"]
    edited = folder / "fmislave" / "variables.py"
    edited.write_text(edited.read_text(encoding="utf-8") + "\nimport sys\nsys._probe_marker = 1\n",
                      encoding="utf-8")
    got = _import_bundle(folder)
    assert got["marker"] == 1
    assert [p.replace("\\", "/").rsplit("/", 2)[-2:] for p in got["compiled"]] == \
        [["fmislave", "variables.py"]]


def test_an_interpreter_without_a_pyc_compiles_the_source(fmus, tmp_path):
    """The pycs removed (an interpreter the build did not find): the same bundle imports
    from source."""
    with zipfile.ZipFile(fmus["AUVPlant"]) as z:
        z.extractall(tmp_path, [n for n in z.namelist() if n.startswith("resources/python/")
                                and "__pycache__" not in n])
    got = _import_bundle(tmp_path / "resources" / "python")
    assert len(got["compiled"]) >= 4
    assert "_probe_bundle.auvplant.plant" in got["modules"]


def test_bytecode_is_deterministic():
    """Three builds (fresh interpreters, each with another hash seed unless the build fixes
    it) give the same bytes, with a set constant (marshalled in hash order before CPython
    3.11), for every interpreter the build finds; the name inside is the path in the FMU."""
    files = {"resources/python/m.py": b"def f(x):\n    return x in {'a', 'b', 'c', 'd', 'e'}\n",
             "resources/python/p/__init__.py": b"X = frozenset({'u', 'v', 'w'})\n"}
    pythons = interpreters()
    runs = [bytecode_files([files], pythons)[0] for _ in range(3)]
    assert f"resources/python/__pycache__/m.{TAG}.pyc" in runs[0]
    assert f"resources/python/p/__pycache__/__init__.{TAG}.pyc" in runs[0]
    assert len(runs[0]) == 2 * len(pythons)
    assert runs[0] == runs[1] == runs[2]
    assert b"resources/python/m.py" in runs[0][f"resources/python/__pycache__/m.{TAG}.pyc"]
