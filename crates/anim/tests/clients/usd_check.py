"""Reads a psi animation.usda with pxr (PyPI usd-core) and prints what it found as JSON.

usage: usd_check.py ANIMATION.usda EXPECTED.f32

EXPECTED.f32 holds the frames as the test computed them: frame after frame, x y z per vertex,
little-endian f32. The report has the stage metadata, the meshes, the time codes of `points`,
which frames differ from EXPECTED (bit for bit), whether every extent sample is the one
UsdGeom computes from the points, the primvars, and every issue that UsdValidation's
validators (all of them that are registered) report.
"""

import json
import sys

from pxr import Usd, UsdGeom, UsdValidation


def main(path, expected_path):
    stage = Usd.Stage.Open(path)
    report = {
        "defaultPrim": stage.GetDefaultPrim().GetName() if stage.GetDefaultPrim() else None,
        "upAxis": UsdGeom.GetStageUpAxis(stage),
        "metersPerUnit": UsdGeom.GetStageMetersPerUnit(stage),
        "startTimeCode": stage.GetStartTimeCode(),
        "endTimeCode": stage.GetEndTimeCode(),
        "timeCodesPerSecond": stage.GetTimeCodesPerSecond(),
        "framesPerSecond": stage.GetFramesPerSecond(),
    }
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    report["meshes"] = [str(p.GetPath()) for p in meshes]
    mesh = UsdGeom.Mesh(meshes[0])
    report["subdivisionScheme"] = mesh.GetSubdivisionSchemeAttr().Get()
    counts = mesh.GetFaceVertexCountsAttr().Get()
    report["faces"] = len(counts)
    report["allTriangles"] = all(c == 3 for c in counts)
    report["faceVertexIndices"] = len(mesh.GetFaceVertexIndicesAttr().Get())

    points = mesh.GetPointsAttr()
    codes = points.GetTimeSamples()
    report["timeSamples"] = [codes[0], codes[-1], len(codes)] if codes else []
    expected = open(expected_path, "rb").read()
    first = points.Get(codes[0])
    frame_bytes = 12 * len(first)
    report["vertices"] = len(first)
    report["expectedFrames"] = len(expected) // frame_bytes
    mismatched = []
    extent_wrong = []
    extents = mesh.GetExtentAttr()
    for k, code in enumerate(codes):
        value = points.Get(code)
        if bytes(memoryview(value)) != expected[k * frame_bytes:(k + 1) * frame_bytes]:
            mismatched.append(k)
        computed = UsdGeom.PointBased.ComputeExtent(value)
        if list(extents.Get(code)) != list(computed):
            extent_wrong.append(k)
    report["mismatchedFrames"] = mismatched
    report["extentTimeSamples"] = len(extents.GetTimeSamples())
    report["wrongExtents"] = extent_wrong

    api = UsdGeom.PrimvarsAPI(mesh.GetPrim())
    primvars = {}
    for name in ["st", "displayColor"]:
        pv = api.GetPrimvar(name)
        if pv and pv.HasValue():
            primvars[name] = {
                "interpolation": pv.GetInterpolation(),
                "values": len(pv.Get()),
                "indexed": pv.IsIndexed(),
                "indices": len(pv.GetIndices()) if pv.IsIndexed() else 0,
                "type": str(pv.GetTypeName()),
            }
    report["primvars"] = primvars

    registry = UsdValidation.ValidationRegistry()
    validators = registry.GetOrLoadAllValidators()
    context = UsdValidation.ValidationContext(validators)
    issues = []
    for error in context.Validate(stage):
        if error.HasNoError():
            continue
        issues.append({
            "type": str(error.GetType()).rsplit(".", 1)[-1],
            "name": error.GetName(),
            "validator": error.GetValidator().GetMetadata().name if error.GetValidator() else "",
            "message": error.GetMessage(),
        })
    report["validators"] = len(validators)
    report["issues"] = issues
    print(json.dumps(report))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
