#pragma once
// Triangle-mesh walls: loading (STL ASCII/binary, OBJ), topology (shared edges and vertices)
// and sphere–triangle closest points classified by feature (face, edge, vertex).
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "solver/dem/contact_law.h"

namespace bedtwin::dem {

struct TriangleMesh {
  std::string name;
  std::vector<Vec3> vertices;
  std::vector<Vec3> vertex_velocities;  // empty: at rest; else one per vertex
  std::vector<std::array<int, 3>> triangles;
  // Topology (build_topology): edge e joins edge_vertices[e]; tri_edges[t][k] is the edge from
  // vertex k to vertex k+1 of triangle t; edge_tris[e] the one or two triangles on it.
  std::vector<std::array<int, 2>> edge_vertices;
  std::vector<std::array<int, 3>> tri_edges;
  std::vector<std::array<int, 2>> edge_tris;  // second = −1 on a boundary edge
  std::vector<int> vertex_first, vertex_edges;  // CSR: edges at each vertex
  // Vertices at one position when the topology was built are one for contact (edges shared,
  // shadowing across them): the first of them represents the others. A mesh whose coincident
  // vertices move apart a little (a sprung pad's copies of the sleeper's nodes) keeps one
  // contact across the seam. Empty: every vertex is its own.
  std::vector<int> vertex_rep;
  int material = 0;

  int rep(int v) const { return vertex_rep.empty() ? v : vertex_rep[static_cast<std::size_t>(v)]; }
  void build_topology();
  Vec3 face_normal(int t) const;
  double bounding_radius() const;
};

// Reads STL (ASCII or binary, detected) or OBJ (v / f lines, polygons fanned) by extension;
// STL vertices are welded where their coordinates agree exactly. Throws naming file and line.
TriangleMesh read_mesh_file(const std::string& path);
TriangleMesh read_stl(const std::string& path);
TriangleMesh read_obj(const std::string& path);
void write_stl_ascii(const TriangleMesh& m, const std::string& path);

// A rectangle [x0,x1]×[y0,y1] at height z split into nx×ny squares of two triangles each.
TriangleMesh make_grid_mesh(double x0, double x1, double y0, double y1, double z, int nx, int ny);

enum class Feature : std::uint8_t { kFace = 0, kEdge = 1, kVertex = 2 };

struct ClosestPoint {
  Vec3 point;
  Feature feature = Feature::kFace;
  int index = 0;  // triangle (face), local edge 0–2, or local vertex 0–2
  double u = 0, v = 0, w = 0;  // barycentric weights of the point on the triangle
};

// Closest point of triangle (a, b, c) to p (Ericson, Real-Time Collision Detection, §5.1.5).
ClosestPoint closest_point_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c);

}  // namespace bedtwin::dem
