"""Building the FMUs: for each FMU of :data:`fmubuild.specs.FMUS` (or the trivial
``Floor<Name>`` FMUs of ``harness bench``), the model description, the bundle, the
compiled layer, the documentation, the validation by fmpy (any finding fails the
build) and the OSP interface description; each as an FMI 2.0 FMU in the output
folder and as an FMI 3.0 FMU in its ``fmi3/`` sub-folder (the same Python model and
variables; FMI 3.0 has no OSP description: libcosim reads FMI 1.0 and 2.0 only).

    python build_fmu.py [--out build] [--only AUVController ...] [--fmi 2 3] [--floor]

Recording the FMUs' reference results and packaging the closed loop (OSP system
structures, the SSP) are the harness's step after the build
(``python -m harness.cosim.postbuild build``, run by ``make fmus``): the build never
imports the harness.
"""
import argparse
import sys
import tempfile
import zipfile
from pathlib import Path

from .bundle import bundle_files, guid as fmu_guid
from .bytecode import bytecode_files, interpreters
from .compile import compile_bridge, compile_layer
from .docs import documentation, external_dependencies, icon_png, write_osp_model_description
from .model_description import initial_dependencies, model_description
from .specs import (BRIDGE_FILE, FMI_FOLDER, FMI_VERSIONS, FMUS, LOCK_FILE, PLATFORM_FOLDER, ROOT,
                    BuildError, floor_specs, load_adapter)

__all__ = ["build_one", "build", "main"]


def build_one(spec, out_dir, bridge_so, tmp, fmi=2, pycs=None):
    """Build ``out_dir/<name>.fmu`` of ``spec`` as an FMI ``fmi`` (2 or 3) FMU and
    validate it; returns its path. ``pycs``: the bundle's bytecode
    (:func:`fmubuild.bytecode.bytecode_files`; default: compiled here), not part of the
    GUID."""
    from fmpy.validation import validate_fmu

    adapter = load_adapter(spec)
    deps = initial_dependencies(spec, adapter.initial_outputs, spec.params_cls)
    files = bundle_files(spec)
    guid = fmu_guid(spec, deps, files, fmi)
    if pycs is None:
        pycs = bytecode_files([files])[0]
    package = "_auvfmu_" + guid.strip("{}").replace("-", "")[:20]
    layer_so = compile_layer(spec, guid, package, tmp, fmi)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{spec.name}.fmu"
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", model_description(spec, deps, guid, fmi))
        platform = PLATFORM_FOLDER[fmi]
        z.write(layer_so, f"binaries/{platform}/{spec.name}.so")
        z.write(bridge_so, f"binaries/{platform}/{BRIDGE_FILE}")
        z.write(bridge_so.with_name(LOCK_FILE), f"binaries/{platform}/{LOCK_FILE}")
        for name, data in files.items():
            z.writestr(name, data)
        for name, data in sorted(pycs.items()):
            z.writestr(name, data)
        z.writestr("documentation/index.html", documentation(spec, fmi))
        z.writestr("documentation/licenses/LICENSE.txt",
                   (ROOT / "LICENSE").read_text(encoding="utf-8"))
        z.writestr("model.png" if fmi == 2 else "terminalsAndIcons/icon.png", icon_png(spec))
        z.writestr("documentation/externalDependencies.txt", external_dependencies(spec, fmi))
    problems = validate_fmu(str(target))
    if problems:
        raise BuildError(f"{target.name} (FMI {fmi}.0) failed fmpy validation:\n  "
                         + "\n  ".join(problems))
    if fmi == 2:
        write_osp_model_description(spec, target)
    return target



def build(out, only=None, floor=False, log=print, fmi=FMI_VERSIONS):
    """Build the FMUs (or the floor FMUs) into ``out``, for each FMI version of ``fmi``
    (FMI 3.0 into ``out/fmi3``); returns their paths. Raises :class:`BuildError`."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    targets = []
    with tempfile.TemporaryDirectory() as tmp:
        bridge_so = compile_bridge(tmp)
        if floor:
            fmi = (2,)   # harness bench measures the FMI 2.0 boundary
        specs = [s for s in (floor_specs(tmp) if floor else FMUS) if not only or s.name in only]
        # the bytecode of every bundle, one process per interpreter (the same for both FMI versions)
        pythons = interpreters()
        all_pycs = bytecode_files([bundle_files(s) for s in specs], pythons)
        log("bytecode for " + ", ".join(f"CPython {a}.{b}" for a, b in pythons))
        for spec, pycs in zip(specs, all_pycs):
            for version in fmi:
                target = build_one(spec, out / FMI_FOLDER[version], bridge_so, tmp, version, pycs)
                n = len(spec.inputs) + len(spec.outputs) + len(spec.parameters)
                shown = (target.resolve().relative_to(Path.cwd())
                         if target.resolve().is_relative_to(Path.cwd()) else target)
                log(f"built {shown} (FMI {version}.0): {n} variables ({len(spec.inputs)} in, "
                    f"{len(spec.outputs)} out, {len(spec.parameters)} parameters), fmpy "
                    "validation: no findings")
                targets.append(target)
    return targets


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="build", help="output folder (default: build)")
    ap.add_argument("--only", nargs="*", help="build only these FMUs")
    ap.add_argument("--fmi", nargs="+", type=int, choices=FMI_VERSIONS, default=list(FMI_VERSIONS),
                    help="FMI versions to build (default: 2 3; FMI 3.0 into OUT/fmi3)")
    ap.add_argument("--floor", action="store_true",
                    help="build the trivial Floor<Name> FMUs of 'harness bench' instead")
    args = ap.parse_args(argv)
    try:
        build(args.out, args.only, args.floor, fmi=tuple(args.fmi))
    except BuildError as e:
        print(f"build_fmu: {e}", file=sys.stderr)
        return 1
    return 0
