# Opens a saved bed in ParaView itself (pvpython): the spheres (VTU with radius and clump_id)
# and the sleeper mesh, checks the sphere count against bed.json and that no sphere centre lies
# inside the sleeper's bounds.
# Usage: pvpython load_bed.py DIR
import json
import sys
from paraview import simple, servermanager

folder = sys.argv[1]
meta = json.load(open(folder + "/bed.json"))
s = simple.XMLUnstructuredGridReader(FileName=[folder + "/bed.vtu"])
s.UpdatePipeline()
sd = servermanager.Fetch(s)
n = sd.GetNumberOfPoints()
assert n == meta["report"]["spheres"], (n, meta["report"]["spheres"])
clumps = sd.GetPointData().GetArray("clump_id").GetRange()
assert clumps[1] + 1 == meta["report"]["stones"], (clumps, meta["report"]["stones"])
m = simple.XMLUnstructuredGridReader(FileName=[folder + "/sleeper1.vtu"])
m.UpdatePipeline()
md = servermanager.Fetch(m)
b = md.GetBounds()
inside = 0
for i in range(n):
    x = sd.GetPoint(i)
    if b[0] < x[0] < b[1] and b[2] < x[1] < b[3] and b[4] < x[2] < b[5]:
        inside += 1
assert inside == 0, inside
print("paraview read the bed:", n, "spheres,", meta["report"]["stones"], "stones, sleeper with", md.GetNumberOfCells(), "cells")
