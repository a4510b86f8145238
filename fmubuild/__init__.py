"""The build of the project's FMUs (``python build_fmu.py``; ``make fmus``).

For each FMU, as an FMI 2.0 FMU in the output folder and as an FMI 3.0 FMU in its
``fmi3/`` sub-folder, from its interface tables (:data:`fmislave.variables.Variable`), its
model adapter script and the packages it bundles:

1. :mod:`fmubuild.model_description`: ``modelDescription.xml`` of FMI 2.0 or 3.0 (units with display
   units, variables with start, min/max and selector values, log categories, default
   experiment, capability flags, a ``ModelStructure`` with honest dependencies);
2. :mod:`fmubuild.bundle`: the Python code in ``resources/python/``, imported by the
   C layer under a package name unique to the build, and the GUID (a hash of
   everything the FMU carries but the bytecode);
   :mod:`fmubuild.bytecode`: that code's checked hash-based bytecode for each CPython
   3.9-3.13 the build finds (deterministic; a derived cache the interpreter verifies
   against the source, so not in the GUID);
3. :mod:`fmubuild.compile`: the project's FMI layer (``fmu_src/runtime/``: the FMI 2.0
   and FMI 3.0 front-ends over one runtime and bridge);
4. :mod:`fmubuild.docs`: documentation, external dependencies, icon, the OSP
   interface description;
5. :mod:`fmubuild.build`: the FMU file, validated by fmpy (any finding fails the build).

:mod:`fmubuild.specs` says which FMUs there are and where their sources live. The
build imports the FMU-side packages and fmpy, never the harness; recording the
reference results and packaging the closed loop are the harness's step after it
(``python -m harness.cosim.postbuild build``).
"""
from .build import build, build_one, main
from .specs import FMUS, PYTHON_RANGE, PYTHON_RANGE_TEXT, BuildError

__all__ = ["build", "build_one", "main", "FMUS", "PYTHON_RANGE", "PYTHON_RANGE_TEXT",
           "BuildError"]
