"""Blender: the in-betweens of two meshes as shape keys, keyed one after another.

Reads two meshes that share one connectivity (PLY, OBJ or OFF, vertex order kept), computes
``--frames`` in-betweens with Poisson Shape Interpolation and adds them to a new object as
shape keys named ``psi 0.000`` … ``psi 1.000``. Key ``i`` is fully on at scene frame ``i + 1``
and off at the frames next to it, so playing the timeline plays the morph. UVs of the first
mesh become a UV layer. Optionally saves the scene.

In Blender (psi installed into Blender's Python, see the README):

    blender -b -P examples/python/blender_shape_keys.py -- SOURCE TARGET --frames 25 --out morph.blend

With the ``bpy`` module from PyPI (Python 3.11), the same script runs as a plain program:

    python examples/python/blender_shape_keys.py SOURCE TARGET --frames 25 --out morph.blend
"""

import argparse
import sys
from pathlib import Path

import bpy
import numpy as np

import psi


def build_object(name, mesh):
    """A new Blender object with the vertices, triangles and corner UVs of a psi.Mesh."""
    data = bpy.data.meshes.new(name)
    data.from_pydata(mesh.vertices.tolist(), [], mesh.faces.tolist())
    uvs = mesh.corner_uvs
    if uvs is not None:
        # from_pydata makes the loops in face order, three per triangle: corner order.
        layer = data.uv_layers.new(name="UVMap")
        layer.data.foreach_set("uv", np.nan_to_num(uvs).astype(np.float32).ravel())
    data.update()
    obj = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def add_in_betweens(obj, ts, frames):
    """One shape key per frame, keyed so that key i is on at scene frame i + 1 only."""
    obj.shape_key_add(name="Basis", from_mix=False)
    for i, (t, positions) in enumerate(zip(ts, frames)):
        key = obj.shape_key_add(name=f"psi {t:.3f}", from_mix=False)
        key.data.foreach_set("co", positions.astype(np.float32).ravel())
        for frame, value in ((i, 0.0), (i + 1, 1.0), (i + 2, 0.0)):
            key.value = value
            key.keyframe_insert("value", frame=frame)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, len(ts)


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("source", type=Path)
    parser.add_argument("target", type=Path)
    parser.add_argument("--frames", type=int, default=25)
    parser.add_argument("--method", choices=["poisson", "linear"], default="poisson")
    parser.add_argument("--out", type=Path, help="save the scene as this .blend file")
    args = parser.parse_args(argv)
    source, target = psi.read_mesh(args.source), psi.read_mesh(args.target)
    interpolator = psi.Interpolator([source, target], method=args.method)
    ts = np.linspace(0.0, 1.0, args.frames)
    frames = interpolator.frames(ts)
    obj = build_object(args.source.stem, source)
    add_in_betweens(obj, ts, frames)
    print(f"{obj.name}: {len(obj.data.shape_keys.key_blocks) - 1} shape keys, "
          f"{len(obj.data.vertices)} vertices")
    if args.out:
        bpy.ops.wm.save_as_mainfile(filepath=str(args.out.resolve()))
        print(f"saved {args.out}")


if __name__ == "__main__":
    # Inside Blender the script's arguments follow `--`; as a plain program, sys.argv has them.
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    main(argv)
