#include "solver/bed/stone.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

extern "C" {
#include <libqhull_r/qhull_ra.h>
}

#include "solver/dem/generate.h"

namespace bedtwin::bed {

namespace {
constexpr double kPi = 3.14159265358979323846;

std::string lower_ext(const std::string& path) {
  const auto dot = path.find_last_of('.');
  std::string e = dot == std::string::npos ? "" : path.substr(dot + 1);
  for (auto& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}
}  // namespace

MeshMassProperties mesh_mass_properties(const TriangleMesh& m) {
  MeshMassProperties r;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();  // ∫ x xᵀ dV about the origin
  Vec3 first = Vec3::Zero();
  for (const auto& t : m.triangles) {
    const Vec3& a = m.vertices[t[0]];
    const Vec3& b = m.vertices[t[1]];
    const Vec3& c = m.vertices[t[2]];
    const double d = a.dot(b.cross(c));  // 6 × signed volume of the tetrahedron (0, a, b, c)
    r.volume += d / 6.0;
    const Vec3 s = a + b + c;
    first += d / 24.0 * s;
    // Tetrahedron with one vertex at the origin: ∫ x xᵀ = V/20 (Σ vᵢvᵢᵀ + s sᵀ), V = d/6.
    cov += d / 120.0 * (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose());
  }
  if (!(r.volume > 0.0)) return r;
  r.centroid = first / r.volume;
  const Eigen::Matrix3d cc = cov - r.volume * r.centroid * r.centroid.transpose();
  r.inertia = cc.trace() * Eigen::Matrix3d::Identity() - cc;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(r.inertia);
  r.principal_moments = es.eigenvalues();
  r.principal_axes = es.eigenvectors();
  if (r.principal_axes.determinant() < 0) r.principal_axes.col(2) *= -1.0;
  return r;
}

void check_closed_mesh(const TriangleMesh& m, const std::string& what) {
  if (m.triangles.size() < 4) throw std::runtime_error(what + ": a closed stone needs at least 4 triangles, found " + std::to_string(m.triangles.size()));
  std::map<std::pair<int, int>, int> directed;
  for (std::size_t t = 0; t < m.triangles.size(); ++t) {
    const auto& tri = m.triangles[t];
    for (int k = 0; k < 3; ++k) {
      const int a = tri[k], b = tri[(k + 1) % 3];
      if (a == b) throw std::runtime_error(what + ": triangle " + std::to_string(t) + " is degenerate (repeated vertex)");
      if (++directed[{a, b}] > 1)
        throw std::runtime_error(what + ": edge " + std::to_string(a) + "–" + std::to_string(b) +
                                 " is used twice in the same direction (inconsistent orientation or a non-manifold edge)");
    }
  }
  for (const auto& [e, n] : directed)
    if (!directed.count({e.second, e.first}))
      throw std::runtime_error(what + ": the mesh is not closed (edge " + std::to_string(e.first) + "–" +
                               std::to_string(e.second) + " has one triangle)");
  const double v = mesh_mass_properties(m).volume;
  if (!(v > 0.0)) throw std::runtime_error(what + ": the enclosed volume is not positive (triangles face inwards?)");
}

StoneMeasures measure_stone(const TriangleMesh& m) {
  const auto mp = mesh_mass_properties(m);
  StoneMeasures s;
  Vec3 lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
  std::vector<Eigen::Vector2d> cross;
  cross.reserve(m.vertices.size());
  for (const auto& v : m.vertices) {
    const Vec3 q = mp.principal_axes.transpose() * (v - mp.centroid);
    lo = lo.cwiseMin(q);
    hi = hi.cwiseMax(q);
    cross.emplace_back(q.y(), q.z());
  }
  // The smallest principal moment belongs to the long axis (column 0).
  const Vec3 ext = hi - lo;
  s.length = ext.x();
  s.width = std::max(ext.y(), ext.z());
  s.thickness = std::min(ext.y(), ext.z());
  double best = 1e300;
  for (int k = 0; k < 180; ++k) {
    const double th = 0.5 * k * kPi / 180.0;
    const Eigen::Vector2d u(std::cos(th), std::sin(th)), w(-std::sin(th), std::cos(th));
    double u0 = 1e300, u1 = -1e300, w0 = 1e300, w1 = -1e300;
    for (const auto& p : cross) {
      u0 = std::min(u0, p.dot(u)), u1 = std::max(u1, p.dot(u));
      w0 = std::min(w0, p.dot(w)), w1 = std::max(w1, p.dot(w));
    }
    best = std::min(best, std::max(u1 - u0, w1 - w0));
  }
  s.sieve_size = best;
  s.equivalent_diameter = std::cbrt(6.0 * mp.volume / kPi);
  s.elongation = s.length / s.width;
  s.flatness = s.thickness / s.width;
  s.acicular = s.length > 1.8 * s.sieve_size;
  s.laminated = s.thickness < 0.6 * s.sieve_size;
  return s;
}

double winding_number(const TriangleMesh& m, const Vec3& p) {
  double omega = 0.0;
  for (const auto& t : m.triangles) {
    const Vec3 a = m.vertices[t[0]] - p, b = m.vertices[t[1]] - p, c = m.vertices[t[2]] - p;
    const double la = a.norm(), lb = b.norm(), lc = c.norm();
    const double num = a.dot(b.cross(c));
    const double den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    omega += 2.0 * std::atan2(num, den);
  }
  return omega / (4.0 * kPi);
}

double surface_distance(const TriangleMesh& m, const Vec3& p) {
  double d2 = 1e300;
  for (const auto& t : m.triangles) {
    const auto cp = dem::closest_point_on_triangle(p, m.vertices[t[0]], m.vertices[t[1]], m.vertices[t[2]]);
    d2 = std::min(d2, (cp.point - p).squaredNorm());
  }
  return std::sqrt(d2);
}

std::vector<Vec3> sample_surface(const TriangleMesh& m, int n, std::uint64_t seed) {
  double area = 0.0;
  std::vector<double> cum;
  for (const auto& t : m.triangles) {
    area += 0.5 * (m.vertices[t[1]] - m.vertices[t[0]]).cross(m.vertices[t[2]] - m.vertices[t[0]]).norm();
    cum.push_back(area);
  }
  dem::Rng rng(seed);
  std::vector<Vec3> out;
  out.reserve(n);
  for (int k = 0; k < n; ++k) {
    const double u = rng.uniform() * area;
    const auto t = m.triangles[std::min<std::size_t>(std::lower_bound(cum.begin(), cum.end(), u) - cum.begin(), cum.size() - 1)];
    double a = rng.uniform(), b = rng.uniform();
    if (a + b > 1) a = 1 - a, b = 1 - b;
    out.push_back(m.vertices[t[0]] + a * (m.vertices[t[1]] - m.vertices[t[0]]) + b * (m.vertices[t[2]] - m.vertices[t[0]]));
  }
  return out;
}

std::vector<Vec3> fibonacci_sphere(int n) {
  std::vector<Vec3> out;
  out.reserve(n);
  for (int s = 0; s < n; ++s) {
    const double z = 1.0 - (2.0 * s + 1.0) / n, rho = std::sqrt(1.0 - z * z), phi = s * kPi * (3.0 - std::sqrt(5.0));
    out.emplace_back(rho * std::cos(phi), rho * std::sin(phi), z);
  }
  return out;
}

TriangleMesh convex_hull(const std::vector<Vec3>& pts, const std::string& name) {
  std::vector<coordT> coords;
  coords.reserve(3 * pts.size());
  Vec3 mean = Vec3::Zero();
  for (const auto& p : pts) {
    coords.insert(coords.end(), {p.x(), p.y(), p.z()});
    mean += p;
  }
  mean /= static_cast<double>(pts.size());
  qhT qh_storage;
  qhT* qh = &qh_storage;
  qh_zero(qh, stderr);
  char flags[] = "qhull Qt";
  const int code = qh_new_qhull(qh, 3, static_cast<int>(pts.size()), coords.data(), False, flags, nullptr, stderr);
  TriangleMesh mesh;
  mesh.name = name;
  if (code == 0) {
    std::map<int, int> index;
    facetT* facet;
    FORALLfacets {
      std::array<int, 3> tri{};
      int k = 0;
      vertexT *vertex, **vertexp;
      FOREACHvertex_(facet->vertices) {
        if (k < 3) {
          const int id = qh_pointid(qh, vertex->point);
          auto [it, added] = index.emplace(id, static_cast<int>(mesh.vertices.size()));
          if (added) mesh.vertices.push_back(pts[id]);
          tri[k] = it->second;
        }
        ++k;
      }
      if (k != 3) continue;
      const Vec3& a = mesh.vertices[tri[0]];
      const Vec3 n = (mesh.vertices[tri[1]] - a).cross(mesh.vertices[tri[2]] - a);
      if (n.dot(a - mean) < 0) std::swap(tri[1], tri[2]);
      mesh.triangles.push_back(tri);
    }
  }
  qh_freeqhull(qh, !qh_ALL);
  int curlong = 0, totlong = 0;
  qh_memfreeshort(qh, &curlong, &totlong);
  if (code != 0) throw std::runtime_error("convex hull of stone '" + name + "' failed (Qhull code " + std::to_string(code) + ")");
  return mesh;
}

TriangleMesh synthetic_stone(const SyntheticStoneParams& p) {
  if (!(p.elongation >= 1.0) || !(p.flatness > 0.0 && p.flatness <= 1.0) || p.cuts < 0 || p.cuts > 200 ||
      !(p.cut_depth >= 0.0 && p.cut_depth < 0.6) || !(p.sieve_size > 0.0))
    throw std::invalid_argument("synthetic stone '" + p.name +
                                "': need elongation ≥ 1, 0 < flatness ≤ 1, 0 ≤ cuts ≤ 200, 0 ≤ cut_depth < 0.6, sieve_size > 0");
  dem::Rng rng(p.seed * 0x9e3779b97f4a7c15ULL + 17);
  // Half-spaces n·x ≤ d: the block, then the fracture planes, each cutting off a random
  // corner or edge to a depth of up to cut_depth of the block's extent in that direction.
  const Vec3 half(0.5 * p.elongation, 0.5, 0.5 * p.flatness);
  std::vector<std::pair<Vec3, double>> planes;
  for (int a = 0; a < 3; ++a) {
    planes.emplace_back(Vec3::Unit(a), half[a]);
    planes.emplace_back(-Vec3::Unit(a), half[a]);
  }
  for (int k = 0; k < p.cuts; ++k) {
    const double z = rng.uniform(-1.0, 1.0), phi = rng.uniform(0.0, 2.0 * kPi);
    const double rho = std::sqrt(std::max(0.0, 1.0 - z * z));
    const Vec3 u(rho * std::cos(phi), rho * std::sin(phi), z);
    const double reach = half.cwiseProduct(u.cwiseAbs()).sum();  // support of the block along u
    planes.emplace_back(u, reach * (1.0 - p.cut_depth * rng.uniform(0.3, 1.0)));
  }
  // Polar duality: the polytope's vertices are the facets of the hull of the points n/d.
  std::vector<Vec3> dual;
  for (const auto& [n, d] : planes) dual.push_back(n / d);
  const TriangleMesh dh = convex_hull(dual, p.name);
  std::vector<Vec3> corners;
  for (const auto& t : dh.triangles) {
    const Vec3& a = dh.vertices[t[0]];
    const Vec3 m = (dh.vertices[t[1]] - a).cross(dh.vertices[t[2]] - a);
    const double off = m.dot(a);
    if (off > 1e-12 * m.norm()) corners.push_back(m / off);
  }
  TriangleMesh m = convex_hull(corners, p.name);
  // Into the principal frame, centroid at the origin, long axis along x, then to sieve size.
  const auto mp = mesh_mass_properties(m);
  for (auto& v : m.vertices) v = mp.principal_axes.transpose() * (v - mp.centroid);
  const double scale = p.sieve_size / measure_stone(m).sieve_size;
  for (auto& v : m.vertices) v *= scale;
  m.build_topology();
  return m;
}

std::vector<SyntheticStoneParams> default_stone_params() {
  // Four shapes spanning what crushed granite ballast looks like: near-cubic, elongated,
  // flattish and an in-between one, each a block with 7–10 fracture planes; all pass the
  // needle and flake tests.
  std::vector<SyntheticStoneParams> v(4);
  v[0] = {"stone_A", 1.45, 0.80, 8, 0.35, 1.0, 11};
  v[1] = {"stone_B", 1.75, 0.75, 10, 0.30, 1.0, 23};
  v[2] = {"stone_C", 1.50, 0.65, 7, 0.35, 1.0, 37};
  v[3] = {"stone_D", 1.35, 0.85, 9, 0.40, 1.0, 41};
  return v;
}

void write_obj(const TriangleMesh& m, const std::string& path) {
  std::ofstream f(path);
  if (!f) throw std::runtime_error("cannot write " + path);
  f << "# " << m.name << ": " << m.vertices.size() << " vertices, " << m.triangles.size() << " triangles (m)\n";
  f.precision(9);
  for (const auto& v : m.vertices) f << "v " << v.x() << " " << v.y() << " " << v.z() << "\n";
  for (const auto& t : m.triangles) f << "f " << t[0] + 1 << " " << t[1] + 1 << " " << t[2] + 1 << "\n";
  if (!f) throw std::runtime_error("write failed: " + path);
}

TriangleMesh read_ply(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error("cannot open " + path);
  auto fail = [&](const std::string& why) { return std::runtime_error(path + ": " + why); };
  std::string line;
  std::getline(f, line);
  if (line.rfind("ply", 0) != 0) throw fail("not a PLY file (no 'ply' magic)");
  enum class Fmt { kAscii, kLittle, kBig } fmt = Fmt::kAscii;
  struct Prop { std::string name, type, count_type; bool list = false; };
  struct Element { std::string name; long count = 0; std::vector<Prop> props; };
  std::vector<Element> elements;
  bool header_done = false;
  while (std::getline(f, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream ss(line);
    std::string kw;
    ss >> kw;
    if (kw == "format") {
      std::string fm;
      ss >> fm;
      if (fm == "ascii") fmt = Fmt::kAscii;
      else if (fm == "binary_little_endian") fmt = Fmt::kLittle;
      else if (fm == "binary_big_endian") fmt = Fmt::kBig;
      else throw fail("unknown format '" + fm + "'");
    } else if (kw == "element") {
      Element e;
      ss >> e.name >> e.count;
      if (!ss || e.count < 0) throw fail("bad element line '" + line + "'");
      elements.push_back(e);
    } else if (kw == "property") {
      if (elements.empty()) throw fail("property before any element");
      Prop p;
      ss >> p.type;
      if (p.type == "list") {
        p.list = true;
        ss >> p.count_type >> p.type;
      }
      ss >> p.name;
      elements.back().props.push_back(p);
    } else if (kw == "end_header") {
      header_done = true;
      break;
    }
  }
  if (!header_done) throw fail("no end_header");
  auto type_size = [&](const std::string& t) -> int {
    if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
    if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
    if (t == "int" || t == "uint" || t == "float" || t == "int32" || t == "uint32" || t == "float32") return 4;
    if (t == "double" || t == "float64") return 8;
    throw fail("unknown property type '" + t + "'");
  };
  auto read_value = [&](const std::string& t) -> double {
    if (fmt == Fmt::kAscii) {
      double v;
      if (!(f >> v)) throw fail("truncated data");
      return v;
    }
    const int n = type_size(t);
    unsigned char b[8];
    if (!f.read(reinterpret_cast<char*>(b), n)) throw fail("truncated data");
    if (fmt == Fmt::kBig) std::reverse(b, b + n);
    if (t == "float" || t == "float32") { float x; std::memcpy(&x, b, 4); return x; }
    if (t == "double" || t == "float64") { double x; std::memcpy(&x, b, 8); return x; }
    if (t == "char" || t == "int8") return static_cast<std::int8_t>(b[0]);
    if (t == "uchar" || t == "uint8") return b[0];
    if (t == "short" || t == "int16") { std::int16_t x; std::memcpy(&x, b, 2); return x; }
    if (t == "ushort" || t == "uint16") { std::uint16_t x; std::memcpy(&x, b, 2); return x; }
    if (t == "int" || t == "int32") { std::int32_t x; std::memcpy(&x, b, 4); return x; }
    std::uint32_t x;
    std::memcpy(&x, b, 4);
    return x;
  };
  TriangleMesh m;
  m.name = path;
  for (const auto& e : elements) {
    for (long i = 0; i < e.count; ++i) {
      Vec3 v = Vec3::Zero();
      std::vector<int> face;
      for (const auto& p : e.props) {
        if (p.list) {
          const double n = read_value(p.count_type);
          if (!(n >= 0 && n < 1e6)) throw fail("bad list length in element '" + e.name + "'");
          for (int k = 0; k < static_cast<int>(n); ++k) face.push_back(static_cast<int>(read_value(p.type)));
        } else {
          const double x = read_value(p.type);
          if (p.name == "x") v.x() = x;
          else if (p.name == "y") v.y() = x;
          else if (p.name == "z") v.z() = x;
        }
      }
      if (e.name == "vertex") m.vertices.push_back(v);
      if (e.name == "face") {
        if (face.size() < 3) throw fail("face " + std::to_string(i) + " has fewer than 3 vertices");
        for (int idx : face)
          if (idx < 0 || idx >= static_cast<int>(m.vertices.size()))
            throw fail("face " + std::to_string(i) + " names vertex " + std::to_string(idx) + " that does not exist");
        for (std::size_t k = 1; k + 1 < face.size(); ++k) m.triangles.push_back({face[0], face[k], face[k + 1]});
      }
    }
  }
  if (m.triangles.empty()) throw fail("no faces");
  m.build_topology();
  return m;
}

TriangleMesh read_stone_mesh(const std::string& path) {
  TriangleMesh m = lower_ext(path) == "ply" ? read_ply(path) : dem::read_mesh_file(path);
  // Accept consistently inward-oriented meshes by flipping them.
  if (mesh_mass_properties(m).volume < 0)
    for (auto& t : m.triangles) std::swap(t[1], t[2]);
  check_closed_mesh(m, path);
  m.build_topology();
  return m;
}

}  // namespace bedtwin::bed
