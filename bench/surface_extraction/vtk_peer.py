#!/usr/bin/python3
# bench/surface_extraction/vtk_peer.py — the VTK peer of bench_surface_extraction (run with
# Debian's /usr/bin/python3, which has python3-vtk9). Reads a raw float32 volume (x fastest),
# times vtkFlyingEdges3D and vtkMarchingCubes at the iso level (best of N runs), and runs the
# conventional pipeline flying edges -> vtkWindowedSincPolyDataFilter -> vtkQuadricDecimation to
# a triangle budget, writing that mesh (index coordinates) as raw binary for the C++ side.
# Usage: vtk_peer.py RAW NX NY NZ ISO BUDGET OUT_MESH  -> prints one JSON line.
import json, sys, time
import numpy as np
import vtk
from vtk.util import numpy_support

raw, nx, ny, nz, iso, budget, out = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), float(sys.argv[5]), int(sys.argv[6]), sys.argv[7]
data = np.fromfile(raw, dtype=np.float32)
assert data.size == nx * ny * nz, "raw file size does not match dimensions"
img = vtk.vtkImageData()
img.SetDimensions(nx, ny, nz)
img.SetSpacing(1, 1, 1)
img.SetOrigin(0, 0, 0)
img.GetPointData().SetScalars(numpy_support.numpy_to_vtk(data, deep=1, array_type=vtk.VTK_FLOAT))

def best(make, runs=5):
    t, out = 1e9, None
    for _ in range(runs):
        f = make()
        f.SetInputData(img)
        f.SetValue(0, iso)
        t0 = time.perf_counter(); f.Update(); t = min(t, time.perf_counter() - t0)
        out = f.GetOutput()
    return t, out

vtk.vtkMultiThreader.SetGlobalMaximumNumberOfThreads(1)
t_fe, fe = best(vtk.vtkFlyingEdges3D)
t_mc, mc = best(vtk.vtkMarchingCubes)
smooth = vtk.vtkWindowedSincPolyDataFilter()
smooth.SetInputData(fe)
smooth.SetNumberOfIterations(20)
smooth.SetPassBand(0.1)
smooth.NormalizeCoordinatesOn()
smooth.Update()
dec = vtk.vtkQuadricDecimation()
dec.SetInputConnection(smooth.GetOutputPort())
n0 = smooth.GetOutput().GetNumberOfPolys()
dec.SetTargetReduction(max(0.0, 1.0 - budget / max(1, n0)))
dec.Update()
m = dec.GetOutput()
pts = numpy_support.vtk_to_numpy(m.GetPoints().GetData()).astype(np.float64)
polys = numpy_support.vtk_to_numpy(m.GetPolys().GetData()).reshape(-1, 4)[:, 1:].astype(np.int32)
with open(out, "wb") as f:
    np.array([pts.shape[0], polys.shape[0]], dtype=np.int64).tofile(f)
    pts.tofile(f)
    polys.tofile(f)
print(json.dumps({"flying_edges_s": t_fe, "marching_cubes_s": t_mc,
                  "flying_edges_triangles": fe.GetNumberOfPolys(),
                  "pipeline_triangles": int(polys.shape[0])}))
