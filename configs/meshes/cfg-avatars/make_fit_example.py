"""Makes the target and the landmarks of configs/avatars-fit.toml from cfg-avatars.

    python make_fit_example.py DATA_DIR

DATA_DIR holds cfg-avatars' avatar_001.ply and avatar_005.ply (one body in two poses, same
connectivity). Writes, beside this script:

- avatar_005-remeshed.ply: avatar_005 decimated by quadric edge collapse (the PyPI package
  fast-simplification, 0.2.0) to 40 % of its faces: the same shape, with vertices and faces
  that have nothing in common with avatar_001's.
- avatar_001-005.txt: 20 landmarks `source_vertex x y z`: avatar_001 vertices spread over the
  body by farthest-point sampling (hands, feet, head, ...), each with its place on avatar_005
  (the original pose shares avatar_001's connectivity, so that place is known exactly; a user
  would click it on the target).
"""

import struct
import sys
from pathlib import Path

import fast_simplification
import numpy as np


def read_ascii_ply(path):
    lines = Path(path).read_text().splitlines()
    end = lines.index("end_header")
    counts = {}
    for line in lines[:end]:
        if line.startswith("element"):
            _, name, n = line.split()
            counts[name] = int(n)
    v = counts["vertex"]
    points = np.array([l.split()[:3] for l in lines[end + 1 : end + 1 + v]], dtype=np.float64)
    faces = np.array(
        [l.split()[1:4] for l in lines[end + 1 + v : end + 1 + v + counts["face"]]], dtype=np.int64
    )
    return points, faces


def write_binary_ply(path, points, faces):
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        "comment avatar_005 of cfg-avatars (MIT), decimated by make_fit_example.py\n"
        f"element vertex {len(points)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    with open(path, "wb") as f:
        f.write(header.encode())
        f.write(np.asarray(points, dtype="<f4").tobytes())
        for a, b, c in faces:
            f.write(struct.pack("<Biii", 3, a, b, c))


def farthest_points(points, count):
    chosen = [int(np.argmax(points[:, 1]))]  # the top of the head
    distance = np.linalg.norm(points - points[chosen[0]], axis=1)
    while len(chosen) < count:
        chosen.append(int(np.argmax(distance)))
        distance = np.minimum(distance, np.linalg.norm(points - points[chosen[-1]], axis=1))
    return chosen


def main():
    data = Path(sys.argv[1])
    here = Path(__file__).resolve().parent
    source, _ = read_ascii_ply(data / "avatar_001.ply")
    pose, faces = read_ascii_ply(data / "avatar_005.ply")
    points, reduced = fast_simplification.simplify(
        pose.astype(np.float32), faces.astype(np.int32), target_reduction=0.6
    )
    write_binary_ply(here / "avatar_005-remeshed.ply", points, reduced)
    with open(here / "avatar_001-005.txt", "w") as f:
        f.write("# avatar_001 vertex -> its place on avatar_005 (x y z), made by make_fit_example.py\n")
        for v in farthest_points(source, 20):
            x, y, z = pose[v]
            f.write(f"{v} {x:.6f} {y:.6f} {z:.6f}\n")
    print(f"target: {len(points)} vertices, {len(reduced)} faces")


main()
