#include "solver/dem/mesh.h"

#include <algorithm>
#include <cstring>
#include <fstream>
#include <array>
#include <map>
#include <sstream>
#include <stdexcept>

#include "solver/common/atomic_file.h"

namespace bedtwin::dem {

void TriangleMesh::build_topology() {
  const int nv = static_cast<int>(vertices.size());
  for (const auto& t : triangles)
    for (int k = 0; k < 3; ++k)
      if (t[k] < 0 || t[k] >= nv) throw std::invalid_argument("mesh '" + name + "': triangle vertex index out of range");
  // Coincident vertices: the first at each position represents the others.
  vertex_rep.assign(static_cast<std::size_t>(nv), 0);
  bool welded = false;
  {
    std::map<std::array<double, 3>, int> at_position;
    for (int v = 0; v < nv; ++v) {
      const auto it = at_position.emplace(std::array<double, 3>{vertices[v].x(), vertices[v].y(), vertices[v].z()}, v).first;
      vertex_rep[static_cast<std::size_t>(v)] = it->second;
      welded = welded || it->second != v;
    }
  }
  if (!welded) vertex_rep.clear();
  std::map<std::pair<int, int>, int> ids;
  edge_vertices.clear();
  edge_tris.clear();
  tri_edges.assign(triangles.size(), {0, 0, 0});
  for (std::size_t t = 0; t < triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      const int a = rep(triangles[t][k]), b = rep(triangles[t][(k + 1) % 3]);
      const auto key = std::minmax(a, b);
      auto it = ids.find(key);
      if (it == ids.end()) {
        it = ids.emplace(key, static_cast<int>(edge_vertices.size())).first;
        edge_vertices.push_back({key.first, key.second});
        edge_tris.push_back({static_cast<int>(t), -1});
      } else if (edge_tris[it->second][1] < 0) {
        edge_tris[it->second][1] = static_cast<int>(t);
      }  // a third triangle on an edge (non-manifold) keeps the first two
      tri_edges[t][k] = it->second;
    }
  vertex_first.assign(nv + 1, 0);
  for (const auto& e : edge_vertices) {
    ++vertex_first[e[0] + 1];
    ++vertex_first[e[1] + 1];
  }
  for (int v = 0; v < nv; ++v) vertex_first[v + 1] += vertex_first[v];
  vertex_edges.assign(vertex_first[nv], 0);
  std::vector<int> at(vertex_first.begin(), vertex_first.end() - 1);
  for (std::size_t e = 0; e < edge_vertices.size(); ++e) {
    vertex_edges[at[edge_vertices[e][0]]++] = static_cast<int>(e);
    vertex_edges[at[edge_vertices[e][1]]++] = static_cast<int>(e);
  }
}

Vec3 TriangleMesh::face_normal(int t) const {
  const auto& tr = triangles[t];
  return (vertices[tr[1]] - vertices[tr[0]]).cross(vertices[tr[2]] - vertices[tr[0]]).normalized();
}

double TriangleMesh::bounding_radius() const {
  Vec3 c = Vec3::Zero();
  for (const Vec3& v : vertices) c += v;
  c /= std::max<std::size_t>(1, vertices.size());
  double r = 0;
  for (const Vec3& v : vertices) r = std::max(r, (v - c).norm());
  return r;
}

namespace {

struct Welder {
  std::map<std::array<double, 3>, int> ids;
  TriangleMesh* m;
  int id(const Vec3& v) {
    const std::array<double, 3> k{v.x(), v.y(), v.z()};
    auto it = ids.find(k);
    if (it != ids.end()) return it->second;
    m->vertices.push_back(v);
    return ids[k] = static_cast<int>(m->vertices.size()) - 1;
  }
};

bool degenerate(const TriangleMesh& m, const std::array<int, 3>& t) {
  if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) return true;
  return (m.vertices[t[1]] - m.vertices[t[0]]).cross(m.vertices[t[2]] - m.vertices[t[0]]).squaredNorm() == 0.0;
}

}  // namespace

TriangleMesh read_stl(const std::string& path) {
  const std::string data = bedtwin::read_file(path);
  TriangleMesh m;
  m.name = path;
  Welder w{{}, &m};
  auto add = [&](const Vec3& a, const Vec3& b, const Vec3& c) {
    const std::array<int, 3> t{w.id(a), w.id(b), w.id(c)};
    if (!degenerate(m, t)) m.triangles.push_back(t);
  };
  // Binary: 80-byte header, uint32 count, 50 bytes per triangle; size must match exactly.
  bool binary = false;
  if (data.size() >= 84) {
    std::uint32_t n;
    std::memcpy(&n, data.data() + 80, 4);
    binary = data.size() == 84 + 50ull * n;
  }
  if (binary) {
    std::uint32_t n;
    std::memcpy(&n, data.data() + 80, 4);
    for (std::uint32_t t = 0; t < n; ++t) {
      float f[12];
      std::memcpy(f, data.data() + 84 + 50ull * t, sizeof f);
      Vec3 v[3];
      for (int k = 0; k < 3; ++k) v[k] = Vec3(f[3 + 3 * k], f[4 + 3 * k], f[5 + 3 * k]);
      add(v[0], v[1], v[2]);
    }
  } else {
    std::istringstream in(data);
    std::string line, word;
    int lineno = 0;
    std::vector<Vec3> verts;
    bool solid = false;
    while (std::getline(in, line)) {
      ++lineno;
      std::istringstream ls(line);
      if (!(ls >> word)) continue;
      if (word == "solid") solid = true;
      if (word == "vertex") {
        double x, y, z;
        if (!(ls >> x >> y >> z)) throw std::runtime_error(path + ":" + std::to_string(lineno) + ": expected 'vertex x y z'");
        verts.emplace_back(x, y, z);
      } else if (word == "endloop") {
        if (verts.size() != 3) throw std::runtime_error(path + ":" + std::to_string(lineno) + ": a facet needs exactly 3 vertices");
        add(verts[0], verts[1], verts[2]);
        verts.clear();
      }
    }
    if (!solid) throw std::runtime_error(path + ": neither a binary STL (size does not match its triangle count) nor an ASCII STL ('solid' missing)");
  }
  if (m.triangles.empty()) throw std::runtime_error(path + ": no triangles");
  m.build_topology();
  return m;
}

TriangleMesh read_obj(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open mesh '" + path + "'");
  TriangleMesh m;
  m.name = path;
  std::string line, word;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    std::istringstream ls(line);
    if (!(ls >> word) || word[0] == '#') continue;
    const std::string where = path + ":" + std::to_string(lineno);
    if (word == "v") {
      double x, y, z;
      if (!(ls >> x >> y >> z)) throw std::runtime_error(where + ": expected 'v x y z'");
      m.vertices.emplace_back(x, y, z);
    } else if (word == "f") {
      std::vector<int> idx;
      std::string tok;
      while (ls >> tok) {
        int k;
        try {
          k = std::stoi(tok.substr(0, tok.find('/')));
        } catch (const std::exception&) {
          throw std::runtime_error(where + ": bad face index '" + tok + "'");
        }
        if (k < 0) k = static_cast<int>(m.vertices.size()) + k + 1;  // relative index
        if (k < 1 || k > static_cast<int>(m.vertices.size())) throw std::runtime_error(where + ": face index " + tok + " out of range");
        idx.push_back(k - 1);
      }
      if (idx.size() < 3) throw std::runtime_error(where + ": a face needs at least 3 vertices");
      for (std::size_t k = 1; k + 1 < idx.size(); ++k) {
        const std::array<int, 3> t{idx[0], idx[k], idx[k + 1]};
        if (!degenerate(m, t)) m.triangles.push_back(t);
      }
    }
  }
  if (m.triangles.empty()) throw std::runtime_error(path + ": no faces");
  m.build_topology();
  return m;
}

TriangleMesh read_mesh_file(const std::string& path) {
  std::string ext = path.size() >= 4 ? path.substr(path.size() - 4) : "";
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  if (ext == ".stl") return read_stl(path);
  if (ext == ".obj") return read_obj(path);
  throw std::runtime_error("mesh '" + path + "': unknown format (expected .stl or .obj)");
}

void write_stl_ascii(const TriangleMesh& m, const std::string& path) {
  std::ostringstream os;
  os.precision(17);
  os << "solid " << m.name << "\n";
  for (std::size_t t = 0; t < m.triangles.size(); ++t) {
    const Vec3 n = m.face_normal(static_cast<int>(t));
    os << " facet normal " << n.x() << " " << n.y() << " " << n.z() << "\n  outer loop\n";
    for (int k = 0; k < 3; ++k) {
      const Vec3& v = m.vertices[m.triangles[t][k]];
      os << "   vertex " << v.x() << " " << v.y() << " " << v.z() << "\n";
    }
    os << "  endloop\n endfacet\n";
  }
  os << "endsolid " << m.name << "\n";
  bedtwin::write_file_atomic(path, os.str());
}

TriangleMesh make_grid_mesh(double x0, double x1, double y0, double y1, double z, int nx, int ny) {
  TriangleMesh m;
  m.name = "grid";
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i)
      m.vertices.emplace_back(x0 + (x1 - x0) * i / nx, y0 + (y1 - y0) * j / ny, z);
  auto id = [&](int i, int j) { return j * (nx + 1) + i; };
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      m.triangles.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      m.triangles.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  m.build_topology();
  return m;
}

ClosestPoint closest_point_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return {a, Feature::kVertex, 0, 1, 0, 0};
  const Vec3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return {b, Feature::kVertex, 1, 0, 1, 0};
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return {a + v * ab, Feature::kEdge, 0, 1 - v, v, 0};
  }
  const Vec3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return {c, Feature::kVertex, 2, 0, 0, 1};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return {a + w * ac, Feature::kEdge, 2, 1 - w, 0, w};  // edge c→a is local edge 2
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {b + w * (c - b), Feature::kEdge, 1, 0, 1 - w, w};
  }
  const double denom = 1.0 / (va + vb + vc);
  const double v = vb * denom, w = vc * denom;
  return {a + ab * v + ac * w, Feature::kFace, 0, 1 - v - w, v, w};
}

}  // namespace bedtwin::dem
