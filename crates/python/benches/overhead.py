"""What the module adds to psi-morph's work per frame, in instructions (valgrind's callgrind).

Instruction counts do not depend on the load of a shared machine, where wall-clock timings of
``interpolate.py`` can vary by more than the effect. Symbols are needed, so use the
unstripped library cargo builds, in place of the installed one:

    cargo build --release -p psi-python
    cp target/release/libpsi_python.so .venv/lib/python3.11/site-packages/psi/_psi.abi3.so
    valgrind --tool=callgrind --callgrind-out-file=cg.frames \\
        .venv/bin/python crates/python/benches/overhead.py 25 frames
    callgrind_annotate --inclusive=yes cg.frames | grep -E "(Interpolator::__pymethod_frames__|psi_morph::interpolator::Interpolator::frames) \\["

(``pip install ./crates/python`` puts the stripped one back.) The first line is the method
called from Python, the second the library's work inside it; ``frame`` instead of ``frames``
measures ``frame()`` (compare ``__pymethod_frame__``). Arguments: thousands of vertices of the
benchmark pair (``psi.shapes.twisted_torus``), and ``frames`` (three calls of ``frames`` on 16
times, one thread) or ``frame`` (48 calls of ``frame``).
"""

import sys

import numpy as np

import psi


def main(size, mode):
    a, b, faces = psi.shapes.twisted_torus(size * 1000)
    it = psi.Interpolator([a, b], faces)
    ts = np.arange(16) / 15
    for _ in range(3):
        if mode == "frames":
            it.frames(ts, threads=1)
        else:
            for t in ts:
                it.frame(t)


if __name__ == "__main__":
    main(int(sys.argv[1]), sys.argv[2])
