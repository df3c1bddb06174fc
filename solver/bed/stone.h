#pragma once
// Ballast stones as closed triangle meshes: mass properties, shape measures (principal
// dimensions, square-sieve size, elongation and flakiness), inside tests and surface distance,
// and synthetic angular stones for when no scans are at hand.
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "solver/dem/mesh.h"

namespace bedtwin::bed {

using dem::TriangleMesh;
using Vec3 = Eigen::Vector3d;

// Volume, centroid and inertia tensor per unit density about the centroid of a closed,
// outward-oriented mesh, exactly, by signed tetrahedra from the origin (divergence theorem).
struct MeshMassProperties {
  double volume = 0.0;
  Vec3 centroid = Vec3::Zero();
  Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();
  Eigen::Vector3d principal_moments = Eigen::Vector3d::Zero();  // ascending
  Eigen::Matrix3d principal_axes = Eigen::Matrix3d::Identity();  // columns, right-handed
};
MeshMassProperties mesh_mass_properties(const TriangleMesh& m);

// Throws naming the problem when the mesh is not a closed 2-manifold with consistent
// orientation and positive volume (the conditions the mass properties and inside tests need).
void check_closed_mesh(const TriangleMesh& m, const std::string& what);

// Shape of a stone, the way a ballast laboratory measures it.
struct StoneMeasures {
  double length = 0, width = 0, thickness = 0;  // extents along the principal axes, L ≥ I ≥ S (m)
  // Smallest square aperture the stone passes with its long axis through the sieve: the
  // minimum over rotations about the long axis of the larger projected extent (m).
  double sieve_size = 0;
  double equivalent_diameter = 0;  // of the sphere of equal volume (m)
  double elongation = 0;           // L / I
  double flatness = 0;             // S / I
  // Acicular (needle) and laminated (flake) tests of TB/T 2140 as commonly stated
  // [literature]: length > 1.8 × the mean sieve size of its fraction, thickness < 0.6 × it.
  // The mean sieve size of the fraction is taken as this stone's own sieve size.
  bool acicular = false;
  bool laminated = false;
};
StoneMeasures measure_stone(const TriangleMesh& m);

// Generalised winding number (Jacobson et al. 2013) from triangle solid angles (Van Oosterom &
// Strackee 1983): ≈ 1 inside a closed outward mesh, ≈ 0 outside, robust near the surface.
double winding_number(const TriangleMesh& m, const Vec3& p);
// Distance from p to the mesh surface.
double surface_distance(const TriangleMesh& m, const Vec3& p);

// n points on the surface, area-weighted, deterministic for a seed.
std::vector<Vec3> sample_surface(const TriangleMesh& m, int n, std::uint64_t seed);
// n nearly uniform unit vectors (Fibonacci lattice).
std::vector<Vec3> fibonacci_sphere(int n);

// Convex hull of points (Qhull, triangulated), outward-oriented.
TriangleMesh convex_hull(const std::vector<Vec3>& points, const std::string& name);

// Angular synthetic stone, as crushing makes it: a block elongation : 1 : flatness cut by
// `cuts` random fracture planes (each removes a corner or an edge), built by polar duality with
// Qhull; flat polygonal faces, sharp edges. Then scaled so its sieve size is `sieve_size`.
// Deterministic for a seed.
struct SyntheticStoneParams {
  std::string name = "stone";
  double elongation = 1.3;  // L / I of the block before cutting
  double flatness = 0.7;    // S / I
  int cuts = 8;             // fracture planes
  double cut_depth = 0.35;  // deepest cut, as a fraction of the block's reach in its direction
  double sieve_size = 1.0;  // m; templates are made at unit size and scaled when placed
  std::uint64_t seed = 1;
};
TriangleMesh synthetic_stone(const SyntheticStoneParams& p);

// The four default templates (examples/stones/): angular, of differing elongation and
// flatness, all inside the TB/T 2140 needle and flake limits.
std::vector<SyntheticStoneParams> default_stone_params();

void write_obj(const TriangleMesh& m, const std::string& path);
// Reads PLY (ASCII or binary little/big endian; vertex x y z as float or double, faces as a
// list of vertex indices, polygons fanned). Throws naming file and problem.
TriangleMesh read_ply(const std::string& path);
// STL, OBJ or PLY by extension.
TriangleMesh read_stone_mesh(const std::string& path);

}  // namespace bedtwin::bed
