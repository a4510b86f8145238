"""``python -m fmubuild``: the same as ``python build_fmu.py``."""
import sys

from .build import main

sys.exit(main())
