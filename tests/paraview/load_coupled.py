# Opens a coupled run's ParaView files with ParaView itself: the deformed sleeper (hexahedra
# with displacement) and the bed. Usage: pvpython load_coupled.py OUT_DIR ELEMENTS SPHERES
import sys
from paraview import simple, servermanager

out, elements, spheres = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
s = simple.PVDReader(FileName=out + "/sleeper.pvd")
s.UpdatePipeline(s.TimestepValues[-1])
d = servermanager.Fetch(s)
assert d.GetNumberOfCells() == elements, (d.GetNumberOfCells(), elements)
assert d.GetCellType(0) == 12  # VTK_HEXAHEDRON
u = d.GetPointData().GetArray("displacement")
assert u is not None and d.GetPointData().GetArray("acceleration") is not None
zr = u.GetRange(2)
assert zr[0] < 0, zr  # the sleeper has settled into the bed
p = simple.PVDReader(FileName=out + "/particles.pvd")
p.UpdatePipeline(p.TimestepValues[-1])
assert servermanager.Fetch(p).GetNumberOfPoints() == spheres
print("paraview read the coupled run:", d.GetNumberOfCells(), "sleeper elements, displacement z in", zr, "over",
      len(s.TimestepValues), "frames,", spheres, "spheres")
