"""The scenario benchmark (current, noise, delay, limits; four paths; both laws, presets and
stepping orders): harness.studies.scenarios. A benchmark, not a test: it writes the rows
and prints the outcome counts; the report's "In the sea" section reads the rows.

    python benchmarks/scenarios.py [--out studies/scenarios.json] [--jobs N] [--quick] [--T 20]
"""
import sys

from harness.studies.scenarios import main

if __name__ == "__main__":      # the local dask cluster starts worker processes
    sys.exit(main())
