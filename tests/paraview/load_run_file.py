# Opens a run's XDMF sidecar (results.xmf -> results.h5) with ParaView itself and checks the
# particle snapshot against the run file read with h5py-free VTK: point count and arrays.
# Usage: pvpython load_run_file.py RUN_DIR EXPECTED_SPHERES
import sys
from paraview import simple, servermanager

run, spheres = sys.argv[1], int(sys.argv[2])
r = simple.XDMFReader(FileNames=[run + "/results.xmf"])
r.UpdatePipeline()
d = servermanager.Fetch(r)
n = d.GetNumberOfPoints()
assert n == spheres, (n, spheres)
for name in ("radius", "velocity", "body"):
    assert d.GetPointData().GetArray(name) is not None, name
rad = d.GetPointData().GetArray("radius").GetRange()
assert 0 < rad[0] <= rad[1] < 1, rad
b = d.GetBounds()
assert b[4] >= -0.01, b  # nothing fell through the floor at z = 0
print("paraview read results.xmf:", n, "spheres, radius", rad)
