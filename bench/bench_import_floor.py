"""What the libraries alone cost a fresh process: the floor under ``dough run``'s startup.

Run: ``.venv/bin/python bench/bench_import_floor.py [--repeat 7] [--no-aot]``.

Each figure is a fresh ``python -c`` (median of ``--repeat``, after one that warms the
caches), printed as its wall time and as what it adds to the line it builds on: numpy
and OpenCV; numba's import; the first call of a disk-cached kernel (the moulded
start's relaxation, which every simulated run calls first: numba's compiler target is
set up then); matplotlib's ``Figure`` and the report's two-panel PNG; Hydra's import.
With numba's ``pycc`` available (and not ``--no-aot``) the same kernel is also built
ahead of time into an extension module in a temporary folder (about 10 s), checked to
give the JIT's result to the bit, and loaded without numba: what an ahead-of-time
build of every kernel would save. The last line sums the parts that a run loading
numba, matplotlib and Hydra cannot avoid.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import textwrap
from pathlib import Path

from bench_startup import run_process

_RELAX_CALL = """
h = np.zeros((60, 60)); h[20:40, 20:40] = 0.017
frozen = np.zeros(h.shape, dtype=bool)
n = relax_sweeps(h, 0.001, 3.73, 0.0, frozen, 200, 1e-7)
"""

#: figure -> (the figure it adds to, code).
FIGURES: dict[str, tuple[str | None, str]] = {
    "python": (None, "pass"),
    "numpy+cv2": ("python", "import numpy, cv2"),
    "numba import": ("numpy+cv2", "import numpy, cv2, numba"),
    "first cached kernel": (
        "numpy+cv2",
        "import numpy as np, cv2\nfrom dough_framework.sim.relax import relax_sweeps\n"
        + _RELAX_CALL,
    ),
    "matplotlib Figure": ("numpy+cv2", "import numpy, cv2\nfrom matplotlib.figure import Figure"),
    "report-sized plot": (
        "numpy+cv2",
        textwrap.dedent(
            """
            import numpy, cv2
            from matplotlib.figure import Figure
            fig = Figure(figsize=(7, 6), dpi=100)
            a, b = fig.subplots(2, 1, sharex=True)
            a.plot(range(45), [i / 45 for i in range(45)], "o-", ms=3, label="IoU")
            a.legend(loc="lower right"); a.grid(alpha=0.3)
            b.plot(range(45), [20 - i / 5 for i in range(45)], "o-", ms=3, color="C3")
            fig.savefig(OUT)
            """
        ),
    ),
    "hydra import": ("numpy+cv2", "import numpy, cv2\nimport hydra, hydra.main, omegaconf"),
}


def _aot_build(folder: Path) -> bool:
    """Build the relaxation kernel ahead of time into ``folder``; False without pycc."""
    code = textwrap.dedent(
        f"""
        import warnings
        warnings.simplefilter("ignore")
        from numba.pycc import CC
        from dough_framework.sim.relax import relax_sweeps
        cc = CC("aot_relax")
        cc.output_dir = {str(folder)!r}
        cc.export("relax_sweeps", "i8(f8[:,::1], f8, f8, f8, b1[:,::1], i8, f8)")(
            relax_sweeps.py_func
        )
        cc.compile()
        """
    )
    try:
        run_process([sys.executable, "-c", code], folder, dict(os.environ))
    except SystemExit as failed:
        print(f"ahead-of-time build skipped: {str(failed).splitlines()[-1]}")
        return False
    return True


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--no-aot", action="store_true", help="skip the ahead-of-time build")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        figures = dict(FIGURES)
        if not args.no_aot and _aot_build(folder):
            check = (
                "import numpy as np, cv2, sys\nsys.path.insert(0, FOLDER)\n"
                "from aot_relax import relax_sweeps\n" + _RELAX_CALL + "aot = (n, h.copy())\n"
                "from dough_framework.sim.relax import relax_sweeps\n"
                + _RELAX_CALL
                + "assert 'numba' in sys.modules and aot[0] == n and np.array_equal(aot[1], h)\n"
            )
            run_process(  # the AOT kernel gives the JIT's result, to the bit
                [sys.executable, "-c", check.replace("FOLDER", repr(tmp))], folder, dict(os.environ)
            )
            figures["same kernel, ahead of time"] = (
                "numpy+cv2",
                "import numpy as np, cv2, sys\nsys.path.insert(0, FOLDER)\n"
                "from aot_relax import relax_sweeps\n"
                + _RELAX_CALL
                + "assert 'numba' not in sys.modules\n",
            )
        print(
            f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}; "
            f"median of {args.repeat} fresh processes each"
        )
        wall: dict[str, float] = {}
        for name, (base, code) in figures.items():
            code = code.replace("FOLDER", repr(tmp)).replace("OUT", repr(f"{tmp}/plot.png"))
            cmd = [sys.executable, "-c", code]
            # the first process warms the disk caches (numba's too, in a fresh checkout)
            samples = [run_process(cmd, folder, dict(os.environ)) for _ in range(args.repeat + 1)]
            samples = samples[1:]
            wall[name] = statistics.median(s[0] for s in samples)
            cpu = statistics.median(s[1] for s in samples)
            added = f"  ({wall[name] - wall[base]:+.3f} s on {base})" if base else ""
            print(f"{name:28s} {wall[name]:.3f} s wall {cpu:.3f} s CPU{added}")
        floor = wall["numpy+cv2"] + sum(
            wall[k] - wall["numpy+cv2"]
            for k in ("first cached kernel", "report-sized plot", "hydra import")
        )
        print(
            f"floor of a run loading numba, matplotlib and Hydra: {floor:.2f} s "
            "(before its other kernels, composition, plugins and frame)"
        )
        print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
