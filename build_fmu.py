"""Build, document and validate the project's FMUs (the build is the package
:mod:`fmubuild`; this is its command line).

    python build_fmu.py [--out build] [--only AUVController ...] [--floor]

``make fmus`` runs it, then the harness's step after the build
(``python -m harness.cosim.postbuild build``: reference results, OSP system
structures, the SSP package).
"""
import sys

from fmubuild import main

if __name__ == "__main__":
    sys.exit(main())
