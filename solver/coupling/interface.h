#pragma once
// The DEM ⇄ MFBD interface (paper §2.4, Eqs. 6–10): the finite-element body's surface as a
// triangle mesh the DEM sees, moved with the body's displacements, and the DEM contact forces
// carried back to the element nodes by the hex8 shape functions at each contact point's
// natural coordinates (Eq. 9, F_e = [N]ᵀ P), so force and moment are transferred exactly.
#include <functional>
#include <vector>

#include "solver/dem/system.h"
#include "solver/mfbd/model.h"

namespace bedtwin::coupling {

using mfbd::HexMesh;
using mfbd::Vec;

struct Surface {
  dem::TriangleMesh mesh;             // vertices are FE nodes, in the order of `nodes`
  std::vector<int> nodes;             // vertex → FE node
  std::vector<int> tri_element;       // triangle → element
  std::vector<int> tri_face;          // triangle → local face (0: ζ=−1, 1: ζ=+1, 2: η=−1, 3: η=+1, 4: ξ=−1, 5: ξ=+1)
};

// The boundary faces of a hex mesh (faces of one element only) for which keep(centroid,
// outward normal) holds, each split into two triangles with outward normals.
Surface extract_surface(const HexMesh& mesh, const std::function<bool(const mfbd::Vec3&, const mfbd::Vec3&)>& keep);

// Vertex positions and velocities of the surface for FE displacements u and velocities v.
void surface_state(const HexMesh& mesh, const Surface& s, const Vec& u, const Vec& v, std::vector<dem::Vec3>& x,
                   std::vector<dem::Vec3>& xv);

// Equivalent nodal forces (3 per FE node) of DEM contact loads on the surface; `u` is the
// displacement the surface was at when the loads were computed.
Vec nodal_forces(const HexMesh& mesh, const Surface& s, const Vec& u, const std::vector<dem::DemSystem::MeshLoad>& loads);

// The contacts' tangent stiffness, S_n n nᵀ + S_t (I − n nᵀ) (S_t of sticking contacts), lumped
// on the nodes of the touched face with the face's bilinear weights at the contact point (its
// diagonal, 3 per node, never negative): the stiffness the MFBD side feels from the bed.
Vec interface_stiffness(const HexMesh& mesh, const Surface& s, const Vec& u, const std::vector<dem::DemSystem::MeshLoad>& loads);

// All at once (one inverse map per contact): adds the nodal forces to F, the stiffness to k and
// the contacts' dashpots (the same lumping of their normal and tangential coefficients) to c;
// an empty vector is skipped.
void transfer(const HexMesh& mesh, const Surface& s, const Vec& u, const std::vector<dem::DemSystem::MeshLoad>& loads, Vec& F,
              Vec& k, Vec& c);

// Room `transfer` reuses from call to call: the map of each touched element, built once a call.
struct TransferScratch {
  std::vector<mfbd::Hex8Map> maps;  // per element
  std::vector<unsigned> built;      // per element: the call that built its map
  unsigned call = 0;
};
void transfer(const HexMesh& mesh, const Surface& s, const Vec& u, const std::vector<dem::DemSystem::MeshLoad>& loads, Vec& F,
              Vec& k, Vec& c, TransferScratch& scratch);

}  // namespace bedtwin::coupling
