#pragma once
// Stones in a new sleeper's way on a saved bed. A flexible sleeper (and a pad under it) takes a
// rigid sleeper's place; a pad raises the sleeper by its thickness, into stones beside the rigid
// sleeper's top (crib stones, the shoulder at its end). Those stones are taken out of the bed:
// frozen and set aside above it, where they touch nothing.
#include <vector>

#include "solver/dem/system.h"

namespace bedtwin::coupling {

// Per sphere with its centre above `above`, the deepest overlap with mesh `mesh` (0: none).
std::vector<double> mesh_overlaps(const dem::DemSystem& sys, int mesh, double above);

// The bodies a sleeper surface (mesh `mesh`, bottom at `bottom`) is in the way of: those with a
// sphere whose centre is above the bottom and which the surface overlaps by more than 2 % of the
// sphere's radius beyond its overlap with the rigid box it replaces (`box_overlap`, from
// mesh_overlaps of the box with the same bottom), or whose centre lies inside the surface's box.
// The spheres under the sleeper (centres below its bottom) are never in the way. Sorted, once each.
std::vector<int> bodies_in_the_way(const dem::DemSystem& sys, int mesh, double bottom, const std::vector<double>& box_overlap);

// Moves the bodies out of the bed and freezes them: on a grid about 0.15 m apart inside the
// bed's footprint (the spheres' extent), in layers 0.15 m apart from 0.3 m above its highest
// sphere, in the order given.
void set_aside(dem::DemSystem& sys, const std::vector<int>& bodies);

}  // namespace bedtwin::coupling
