#!/usr/bin/env python3
"""What a whole `psi run` costs per frame, against the goals of the pipeline.

On dt-elephant (42k vertices, from ../shared/data or $PSI_DATA; research data, not bundled), one
thread, binary PLY frames:

    per frame = (CPU of a 300-frame run - CPU of a 2-frame run) / 298      (user + sys)

for poisson with metrics on (the default), poisson with metrics off and linear with metrics off,
and the peak resident memory of 300 frames against 100 (poisson with metrics, and linear). Every measured
run is a separate `psi run` process; its CPU times and peak RSS come from wait4(2). Runs of the
different kinds alternate, so a change in the machine's load spreads over all of them; the
figures are the median over `--runs` repetitions, with the range in brackets.

It then prints the ratios against the goals:

    metrics on          <= 1.15 x metrics off   (per frame)
    linear              <= 0.35 x poisson       (per frame, metrics off: the pipeline's own cost)
    peak RSS(300 frames) <= 1.1 x peak RSS(100 frames)

Usage: python3 benches/run_cost.py [--runs N] [--psi PATH] [--keep DIR]
(builds `cargo build --release` first unless --psi is given). Needs about 500 MB of free disk
for the 300 frames of one run, deleted after each run.
"""

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LONG, SHORT, MEMORY = 300, 2, 100


def data_dir() -> Path:
    base = Path(os.environ["PSI_DATA"]) if "PSI_DATA" in os.environ else ROOT.parent / "shared" / "data"
    return base / "dt-elephant-poses"


def config(models: Path, out: Path, frames: int, method: str, metrics: bool) -> str:
    return (
        "[models]\n"
        f'rest = "{models / "elephant-poses.obj"}"\n'
        f'pose = "{models / "1.obj"}"\n'
        f"[sequence]\nframes = {frames}\n"
        f'[method]\ninterpolator = "{method}"\n'
        f'[output]\ndir = "{out}"\nmesh = ["ply"]\nply = "binary"\n'
        f"metrics = {'true' if metrics else 'false'}\n"
    )


def run_once(psi: Path, work: Path, frames: int, method: str, metrics: bool):
    """CPU seconds (user + sys) and peak RSS in MiB of one `psi run --threads 1`."""
    out = work / "out"
    shutil.rmtree(out, ignore_errors=True)
    toml = work / "run.toml"
    toml.write_text(config(data_dir(), out, frames, method, metrics))
    with open(work / "stderr.txt", "w+b") as err:
        proc = subprocess.Popen(
            [str(psi), "run", str(toml), "--threads", "1", "-q"],
            stdout=subprocess.DEVNULL,
            stderr=err,
        )
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        if proc.returncode != 0:
            err.seek(0)
            sys.exit(f"psi run failed ({proc.returncode}): {err.read().decode()}")
    written = len(list((out / "frames").glob("*.ply")))
    if written != frames:
        sys.exit(f"expected {frames} frames, found {written}")
    shutil.rmtree(out, ignore_errors=True)
    return usage.ru_utime + usage.ru_stime, usage.ru_utime, usage.ru_stime, usage.ru_maxrss / 1024


def describe(values, unit: str, digits: int = 2) -> str:
    med = statistics.median(values)
    return f"{med:.{digits}f} {unit} [{min(values):.{digits}f}–{max(values):.{digits}f}]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=3, help="repetitions of every run (default 3)")
    parser.add_argument("--psi", type=Path, help="the psi binary (default: build target/release/psi)")
    parser.add_argument("--keep", type=Path, help="work folder to use (default: a temporary one)")
    args = parser.parse_args()
    if not (data_dir() / "1.obj").is_file():
        print(f"skipped: {data_dir()} not found (set PSI_DATA to the shared data folder)")
        return
    psi = args.psi
    if psi is None:
        subprocess.run(["cargo", "build", "--release", "-q"], cwd=ROOT, check=True)
        psi = ROOT / "target" / "release" / "psi"
    kinds = {
        "poisson, metrics on": ("poisson", True),
        "poisson, metrics off": ("poisson", False),
        "linear, metrics off": ("linear", False),
    }
    per_frame = {k: [] for k in kinds}
    user_sys = {k: [] for k in kinds}
    peaks = {(kind, n): [] for kind in ("poisson", "linear") for n in (LONG, MEMORY)}
    with tempfile.TemporaryDirectory(dir=args.keep) as tmp:
        work = Path(tmp)
        for run in range(args.runs):
            for name, (method, metrics) in kinds.items():
                long = run_once(psi, work, LONG, method, metrics)
                short = run_once(psi, work, SHORT, method, metrics)
                ms = 1000 * (long[0] - short[0]) / (LONG - SHORT)
                per_frame[name].append(ms)
                user_sys[name].append(
                    (1000 * (long[1] - short[1]) / (LONG - SHORT), 1000 * (long[2] - short[2]) / (LONG - SHORT))
                )
                if (method, metrics) in (("poisson", True), ("linear", False)):
                    peaks[(method, LONG)].append(long[3])
                    peaks[(method, MEMORY)].append(run_once(psi, work, MEMORY, method, metrics)[3])
                print(f"  run {run + 1}: {name}: {ms:.2f} ms per frame", file=sys.stderr, flush=True)
    print(f"psi run --threads 1, dt-elephant (42,321 vertices), binary PLY, {args.runs} runs each")
    print("per frame = (CPU of 300 frames - CPU of 2 frames) / 298, user + sys; median [range]")
    for name in kinds:
        user = statistics.median(u for u, _ in user_sys[name])
        system = statistics.median(s for _, s in user_sys[name])
        print(f"  {name:22} {describe(per_frame[name], 'ms')}  (user {user:.2f}, sys {system:.2f})")
    for kind in ("poisson", "linear"):
        for n in (LONG, MEMORY):
            print(f"  peak RSS, {kind:7} {n} frames   {describe(peaks[(kind, n)], 'MiB', 0)}")
    med = {k: statistics.median(v) for k, v in per_frame.items()}
    ratios = [
        ("metrics on / metrics off", med["poisson, metrics on"] / med["poisson, metrics off"], 1.15),
        ("linear / poisson", med["linear, metrics off"] / med["poisson, metrics off"], 0.35),
    ] + [
        (
            f"peak RSS 300 / 100, {kind}",
            statistics.median(peaks[(kind, LONG)]) / statistics.median(peaks[(kind, MEMORY)]),
            1.1,
        )
        for kind in ("poisson", "linear")
    ]
    print("goals (medians):")
    for name, ratio, goal in ratios:
        verdict = "met" if ratio <= goal else "MISSED"
        print(f"  {name:27} {ratio:.3f}  (goal <= {goal}: {verdict})")


if __name__ == "__main__":
    main()
