"""Read a run's CSV with the standard library and numpy, and plot it with matplotlib.

    python examples/plot_csv.py [RUN.csv] [OUT.png]

Without arguments it plots results/examples/one_run.csv under the current folder
(run examples/one_run.py first, or it makes that run itself). Runs from any folder. `auv-harness plot RUN.csv` draws the
harness's full figure set of any run instead.
"""
import csv
import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")                 # no display needed
import matplotlib.pyplot as plt      # noqa: E402
import numpy as np                   # noqa: E402


def read_run(path):
    """Columns of a run CSV by name (the header is quoted, time comes first)."""
    with open(path, newline="") as f:
        header = next(csv.reader(f))
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, i] for i, name in enumerate(header)}


def main():
    path = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("results/examples/one_run.csv")
    png = Path(sys.argv[2]) if len(sys.argv) > 2 else path.with_suffix(".png")
    if not path.exists() and len(sys.argv) == 1:
        ran = subprocess.run([sys.executable, str(Path(__file__).with_name("one_run.py"))])
        if ran.returncode:
            sys.exit(ran.returncode)                    # one_run.py said why
    if not path.is_file():
        sys.exit(f"{path}: no such file")
    run = read_run(path)
    t = run["time"]
    err = np.sqrt(sum((run[a] - run[a + "_r"]) ** 2 for a in "xyz"))   # |P - P_r| [m]

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ax1.plot(t, err, "k-")
    ax1.set_ylabel("|e| [m]")
    ax1.set_yscale("log")
    for name, unit in (("X", "N"), ("M", "N.m"), ("N", "N.m")):
        ax2.plot(t, run[name], lw=0.8, label=f"{name} [{unit}]")
    ax2.set_ylabel("control input")
    ax2.set_xlabel("t [s]")
    ax2.legend(loc="upper right")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    ax1.set_title(f"{path.name}: {len(t)} steps, final |e| = {err[-1]:.3f} m")
    fig.savefig(png, dpi=100, bbox_inches="tight")
    print(f"read {path} ({len(t)} rows, {len(run)} columns); wrote {png}")


if __name__ == "__main__":
    main()
