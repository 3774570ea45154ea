"""The Rust interpolation benchmark's work, from Python: what the module adds per frame.

Run (with psi installed in the interpreter, e.g. the .venv of tests/all.sh):

    .venv/bin/python crates/python/benches/interpolate.py 10 25 100 runs=20 rounds=3

Sizes are in thousands of vertices. The pair is psi's benchmark pair (``psi.shapes.
twisted_torus``, the mesh of ``crates/morph/benches/interpolate.rs``), on one thread: set-up
(``Interpolator(...)``: transforms and factorization), one frame (``frame(0.37)``), per frame
of a batch of 16 (``frames(ts, threads=1)``, solved eight at a time side by side) and the
linear method's frame. Each round runs the Rust benchmark (``cargo bench -p psi-morph --bench
interpolate``) and then this one, so the two are measured in the same minutes of a shared
machine; the ratios compare the best runs (``python / rust``). Timings are the median of the
runs with the best in parentheses, in milliseconds.
"""

import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import psi

BATCH = 16
REPO = Path(__file__).resolve().parents[3]


def timing(runs, f):
    """(median, best) of `runs` calls of `f`, in milliseconds."""
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        f()
        times.append((time.perf_counter() - start) * 1e3)
    return statistics.median(times), min(times)


def python_row(k, runs):
    """One size: set-up seconds and (median, best) ms of one frame, per batch frame, linear."""
    a, b, faces = psi.shapes.twisted_torus(k * 1000)
    start = time.perf_counter()
    it = psi.Interpolator([a, b], faces)
    setup = time.perf_counter() - start
    one = timing(runs, lambda: it.frame(0.37))
    ts = np.arange(BATCH) / (BATCH - 1)
    batch_runs = max(min(runs, 5), runs // 4)
    batch = tuple(x / BATCH for x in timing(batch_runs, lambda: it.frames(ts, threads=1)))
    linear = psi.Interpolator([a, b], faces, method="linear")
    lin = timing(runs, lambda: linear.frame(0.37))
    return len(a), setup, one, batch, lin


def rust_rows(sizes, runs):
    """The Rust benchmark's rows by vertex count: set-up and (median, best) of the same three."""
    out = subprocess.run(
        ["cargo", "bench", "-q", "-p", "psi-morph", "--bench", "interpolate", "--",
         *map(str, sizes), f"runs={runs}"],
        cwd=REPO, check=True, capture_output=True, text=True,
    ).stdout
    rows = {}
    pair = re.compile(r"([\d.]+) \(([\d.]+)\)")
    for line in out.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 8 or not cells[0].isdigit():
            continue
        parse = lambda c: tuple(map(float, pair.fullmatch(c).groups()))
        rows[int(cells[0])] = (float(cells[1]), parse(cells[3]), parse(cells[4]), parse(cells[7]))
    return rows


def show(t):
    digits = 2 if t[1] < 10 else 1
    return f"{t[0]:.{digits}f} ({t[1]:.{digits}f})"


def main(args):
    runs = next((int(a[5:]) for a in args if a.startswith("runs=")), 11)
    rounds = next((int(a[7:]) for a in args if a.startswith("rounds=")), 1)
    sizes = [int(a) for a in args if a.isdigit()] or [10, 25, 100]
    print("| round | vertices | set-up s py / rust | 1 frame ms py | rust | ratio "
          f"| per frame of {BATCH} ms py | rust | ratio | linear ms py | rust | ratio |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in range(1, rounds + 1):
        rust = rust_rows(sizes, runs)
        for k in sizes:
            n, setup, one, batch, lin = python_row(k, runs)
            rs, rone, rbatch, rlin = rust[n]
            print(f"| {r} | {n} | {setup:.2f} / {rs:.2f} | {show(one)} | {show(rone)} | "
                  f"{one[1] / rone[1]:.2f} | {show(batch)} | {show(rbatch)} | "
                  f"{batch[1] / rbatch[1]:.2f} | {show(lin)} | {show(rlin)} | "
                  f"{lin[1] / rlin[1]:.2f} |", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
