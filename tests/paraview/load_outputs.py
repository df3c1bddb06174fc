# Opens BedTwin's ParaView outputs with ParaView itself (pvpython) and checks what it reads.
# Usage: pvpython load_outputs.py RUN_DIR EXPECTED_SPHERES
import sys
from paraview import simple, servermanager

run, spheres = sys.argv[1], int(sys.argv[2])
p = simple.PVDReader(FileName=run + "/particles.pvd")
p.UpdatePipeline(p.TimestepValues[-1])
d = servermanager.Fetch(p)
assert d.GetNumberOfPoints() == spheres, (d.GetNumberOfPoints(), spheres)
for name in ("radius", "velocity", "force", "clump_id"):
    assert d.GetPointData().GetArray(name) is not None, name
r = d.GetPointData().GetArray("radius").GetRange()
assert 0 < r[0] <= r[1] < 1, r
c = simple.PVDReader(FileName=run + "/contacts.pvd")
c.UpdatePipeline(c.TimestepValues[-1])
cd = servermanager.Fetch(c)
assert cd.GetNumberOfCells() > 0
assert cd.GetCellData().GetArray("force_magnitude") is not None
m = simple.PVDReader(FileName=run + "/mesh0.pvd")
m.UpdatePipeline()
md = servermanager.Fetch(m)
assert md.GetNumberOfCells() > 0 and md.GetPointData().GetArray("contact_load") is not None
print("paraview read", d.GetNumberOfPoints(), "spheres,", cd.GetNumberOfCells(), "contacts,",
      md.GetNumberOfCells(), "mesh triangles over", len(p.TimestepValues), "steps")
