#!/usr/bin/python3
# bench/serial_sections/vtk_peer.py — the VTK peer of bench_serial_sections (run with Debian's
# /usr/bin/python3, which has python3-vtk9): vtkVoxelContoursToSurfaceFilter, VTK's
# serial-section reconstruction (contours rasterised slice by slice, a distance field between
# them, then a contour surface), on the same contours the C++ side reconstructs.
# The filter wants contour polygons on planes of integer z, in voxel units: x and y are divided
# by the in-plane resolution RES (mm), z becomes the slice number, and SetSpacing(RES, RES, dz)
# scales the output back to mm.
# Input: a text file, one line per contour point "phase slice x y z" (heart frame mm, slices
# axial, evenly spaced per phase). Usage: vtk_peer.py CONTOURS [RES=0.5] -> prints one JSON line
# (seconds for all phases, best of 3; mean triangles per mesh; per-phase volumes in ml).
import json, sys, time
from collections import defaultdict
import vtk

rows = defaultdict(lambda: defaultdict(list))
for line in open(sys.argv[1]):
    p, s, x, y, z = line.split()
    rows[int(p)][int(s)].append((float(x), float(y), float(z)))

res = float(sys.argv[2]) if len(sys.argv) > 2 else 0.5

def polydata(phase):
    zs = sorted(phase[s][0][2] for s in phase)
    dz = (zs[-1] - zs[0]) / (len(zs) - 1)
    pts, polys = vtk.vtkPoints(), vtk.vtkCellArray()
    for s in sorted(phase, key=lambda s: phase[s][0][2]):
        c = phase[s]
        k = round((c[0][2] - zs[0]) / dz)
        ids = [pts.InsertNextPoint(q[0] / res, q[1] / res, k) for q in c]
        polys.InsertNextCell(len(ids))
        for i in ids:
            polys.InsertCellPoint(i)
    pd = vtk.vtkPolyData()
    pd.SetPoints(pts)
    pd.SetPolys(polys)
    return pd, dz

inputs = [polydata(rows[p]) for p in sorted(rows)]
best, tris, vols = 1e9, 0, []
for _ in range(3):
    t0 = time.perf_counter()
    outs = []
    for pd, dz in inputs:
        f = vtk.vtkVoxelContoursToSurfaceFilter()
        f.SetInputData(pd)
        f.SetSpacing(res, res, dz)
        f.SetMemoryLimitInBytes(512 * 1024 * 1024)
        f.Update()
        outs.append(f.GetOutput())
    best = min(best, time.perf_counter() - t0)
tris = sum(o.GetNumberOfPolys() for o in outs) / len(outs)
for o in outs:
    tri = vtk.vtkTriangleFilter(); tri.SetInputData(o); tri.Update()
    m = vtk.vtkMassProperties(); m.SetInputData(tri.GetOutput()); m.Update()
    vols.append(m.GetVolume() / 1000.0)
print(json.dumps({"seconds": best, "triangles_per_mesh": tris, "volumes_ml": vols}))
