"""The scenario benchmark (current, noise, delay, limits; four paths; both laws, presets and
stepping orders): harness.studies.scenarios, then its figure (harness.paper.sea_report). A
benchmark, not a test: it writes the rows and the figure and prints the outcome counts; the
report's "In the sea" section reads the rows.

    python benchmarks/scenarios.py [--out studies/scenarios.json] [--jobs N] [--quick] [--T 20]

The figure goes next to the rows, with the suffix .png.
"""
import sys
from pathlib import Path

from harness.paper.sea_report import figure, load
from harness.studies.scenarios import DEFAULT_OUT, main


if __name__ == "__main__":      # the local dask cluster starts worker processes
    code = main()
    out = Path(sys.argv[sys.argv.index("--out") + 1]) if "--out" in sys.argv else DEFAULT_OUT
    print(f"wrote {figure(load(out), out.with_suffix('.png'))}")
    sys.exit(code)
