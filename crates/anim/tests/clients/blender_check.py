"""Plays psi's animation files in Blender (run in the background) and prints what it saw.

usage: blender -b --factory-startup --python-exit-code 1 --python blender_check.py -- \
           DIR FIRST_FRAME FRAMES FPS [REFERENCE.obj]

DIR holds animation.{pc2,mdd,usda,glb} and expected.f32 (the frames, little-endian f32 x y z
per vertex). Checked the way a user works:

- PC2 and MDD: the reference model imported with File > Import > Wavefront (.obj) (defaults:
  the importer keeps the file's vertices and turns Y-up to Z-up with the object's rotation), or
  without REFERENCE a mesh of as many loose vertices, gets a Mesh Cache modifier (defaults, but
  Frame Start = FIRST_FRAME); at scene frame FIRST_FRAME + k its evaluated vertices must be
  frame k, bit for bit.
- USD (when Blender was built with it; Debian's is not: then "USD" is null): File > Import >
  Universal Scene Description (bpy.ops.wm.usd_import, defaults); the mesh
  must come with a Mesh Sequence Cache modifier and show frame k at scene frame FIRST_FRAME + k
  (in its own coordinates; the importer turns a Y-up stage with the object's rotation).
- glTF: File > Import > glTF 2.0 (defaults) with the scene at FPS: one shape key per morph
  target, named frame_N, and at the scene frame of each key exactly its shape key at 1.

The last line printed is `PSI-RESULT {json}`.
"""

import json
import sys
from array import array

import bpy


def evaluated(obj):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    mesh = obj.evaluated_get(depsgraph).data
    coords = array("f", [0.0]) * (3 * len(mesh.vertices))
    mesh.vertices.foreach_get("co", coords)
    return coords


def cache_target(name, reference, first_frame):
    """The object a Mesh Cache modifier goes on."""
    if reference:
        before = set(bpy.data.objects)
        bpy.ops.wm.obj_import(filepath=reference)
        return [o for o in bpy.data.objects if o not in before][0]
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(first_frame) // 3)
    mesh.vertices.foreach_set("co", first_frame)
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def main(directory, first, frames, fps, reference):
    scene = bpy.context.scene
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    expected = array("f")
    with open(f"{directory}/expected.f32", "rb") as f:
        expected.frombytes(f.read())
    n = len(expected) // (3 * frames)
    frame = lambda k: expected[3 * n * k:3 * n * (k + 1)]
    report = {"blender": bpy.app.version_string, "vertices": n}

    # Point caches through the Mesh Cache modifier.
    for fmt in ["PC2", "MDD"]:
        obj = cache_target(fmt, reference, frame(0))
        report["cacheOn"] = "the imported OBJ" if reference else "loose vertices"
        report["objectVertices"] = len(obj.data.vertices)
        mod = obj.modifiers.new("cache", "MESH_CACHE")
        mod.cache_format = fmt
        mod.filepath = f"{directory}/animation.{fmt.lower()}"
        mod.frame_start = first
        wrong = []
        for k in range(frames):
            scene.frame_set(first + k)
            if evaluated(obj) != frame(k):
                wrong.append(k)
        report[fmt] = {"wrongFrames": wrong, "timeMode": mod.time_mode, "axes": [mod.forward_axis, mod.up_axis]}
        bpy.data.objects.remove(obj)

    # USD import, where this Blender was built with USD.
    if not bpy.app.build_options.usd:
        report["USD"] = None
    else:
        check_usd(directory, first, frames, frame, report)

    check_gltf(directory, fps, report)
    print("PSI-RESULT " + json.dumps(report))


def check_usd(directory, first, frames, frame, report):
    scene = bpy.context.scene
    before = set(bpy.data.objects)
    bpy.ops.wm.usd_import(filepath=f"{directory}/animation.usda")
    meshes = [o for o in bpy.data.objects if o not in before and o.type == "MESH"]
    usd = {"meshes": len(meshes), "sceneRange": [scene.frame_start, scene.frame_end]}
    if meshes:
        obj = meshes[0]
        usd["modifiers"] = [m.type for m in obj.modifiers]
        usd["uvMaps"] = list(obj.data.uv_layers.keys())
        usd["colorAttributes"] = list(obj.data.color_attributes.keys())
        usd["rotation"] = [round(a, 6) for a in obj.matrix_world.to_euler()]
        wrong = []
        for k in range(frames):
            scene.frame_set(first + k)
            if evaluated(obj) != frame(k):
                wrong.append(k)
        usd["wrongFrames"] = wrong
    report["USD"] = usd
    for obj in [o for o in bpy.data.objects if o not in before]:
        bpy.data.objects.remove(obj)


def check_gltf(directory, fps, report):
    import numpy

    # Debian's Blender 3.4 glTF add-on still says numpy.bool, which Debian's numpy 1.24 no
    # longer has; it means the builtin.
    if not hasattr(numpy, "bool"):
        numpy.bool = bool
    scene = bpy.context.scene
    scene.render.fps = round(fps)
    scene.render.fps_base = round(fps) / fps
    before = set(bpy.data.objects)
    bpy.ops.import_scene.gltf(filepath=f"{directory}/animation.glb")
    meshes = [o for o in bpy.data.objects if o not in before and o.type == "MESH"]
    gltf = {"meshes": len(meshes)}
    if meshes:
        obj = meshes[0]
        keys = obj.data.shape_keys
        blocks = [b for b in keys.key_blocks][1:] if keys else []
        gltf["shapeKeys"] = len(blocks)
        gltf["names"] = [blocks[0].name, blocks[-1].name] if blocks else []
        action = keys.animation_data.action if keys and keys.animation_data else None
        gltf["actionRange"] = list(action.frame_range) if action else None
        # Each key's frame: the scene frame where its shape key's curve peaks at 1.
        not_one_hot = []
        if action:
            for j, block in enumerate(blocks):
                curve = action.fcurves.find(f'key_blocks["{block.name}"].value')
                peak = max(curve.keyframe_points, key=lambda p: p.co[1])
                scene.frame_set(round(peak.co[0]))
                values = [b.value for b in blocks]
                if values[j] != 1.0 or sum(values) != 1.0:
                    not_one_hot.append(j)
        gltf["notOneHot"] = not_one_hot
    report["glTF"] = gltf


argv = sys.argv[sys.argv.index("--") + 1:]
main(argv[0], int(argv[1]), int(argv[2]), float(argv[3]), argv[4] if len(argv) > 4 else None)
