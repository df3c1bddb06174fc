# Opens the template stones in ParaView itself (pvpython): the mesh (OBJ) and its spheres (VTU
# with a radius array), and checks the spheres lie inside the mesh's bounds.
# Usage: pvpython load_stones.py DIR EXPECTED_SPHERES_PER_STONE
import sys
from paraview import simple, servermanager

folder, per = sys.argv[1], int(sys.argv[2])
total = 0
for name in ("stone_A", "stone_B", "stone_C", "stone_D"):
    m = simple.OpenDataFile(folder + "/" + name + ".obj")
    m.UpdatePipeline()
    md = servermanager.Fetch(m)
    assert md.GetNumberOfCells() > 8, (name, md.GetNumberOfCells())
    s = simple.XMLUnstructuredGridReader(FileName=[folder + "/" + name + "-spheres.vtu"])
    s.UpdatePipeline()
    sd = servermanager.Fetch(s)
    assert sd.GetNumberOfPoints() == per, (name, sd.GetNumberOfPoints())
    r = sd.GetPointData().GetArray("radius").GetRange()
    assert 0 < r[0] <= r[1] < 0.05, r
    mb, sb = md.GetBounds(), sd.GetBounds()
    for a in range(3):
        assert mb[2 * a] <= sb[2 * a] and sb[2 * a + 1] <= mb[2 * a + 1], (name, mb, sb)
    total += sd.GetNumberOfPoints()
print("paraview read 4 stones,", total, "spheres")
