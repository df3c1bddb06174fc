#include "solver/dem/scene.h"

#include <omp.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "solver/common/atomic_file.h"
#include "solver/common/folder_lock.h"
#include "solver/common/progress.h"
#include "solver/dem/generate.h"
#include "solver/dem/surface_angle.h"
#include "solver/dem/vtk_writer.h"

namespace bedtwin::dem {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

[[noreturn]] void fail(const std::string& where, const std::string& what) {
  throw SceneError(where + ": " + what);
}

void allow_keys(const json& j, const std::string& where, std::initializer_list<const char*> keys) {
  if (!j.is_object()) fail(where, "expected an object");
  const std::set<std::string> ok(keys.begin(), keys.end());
  for (const auto& [k, v] : j.items())
    if (!ok.count(k)) {
      std::string list;
      for (const auto& a : ok) list += (list.empty() ? "" : ", ") + a;
      fail(where.empty() ? k : where + "." + k, "unknown key (allowed: " + list + ")");
    }
}

std::string at(const std::string& where, const std::string& key) {
  return where.empty() ? key : where + "." + key;
}

double number(const json& j, const std::string& where, const std::string& key, double def,
              double lo, double hi, bool required = false) {
  if (!j.contains(key)) {
    if (required) fail(at(where, key), "required");
    return def;
  }
  const json& v = j.at(key);
  if (!v.is_number()) fail(at(where, key), "expected a number");
  const double x = v.get<double>();
  if (!std::isfinite(x) || x < lo || x > hi) {
    std::ostringstream os;
    os << "value " << x << " is outside [" << lo << ", " << hi << "]";
    fail(at(where, key), os.str());
  }
  return x;
}

Vec3 vec3(const json& j, const std::string& where, const std::string& key, const Vec3& def,
          bool required = false) {
  if (!j.contains(key)) {
    if (required) fail(at(where, key), "required");
    return def;
  }
  const json& v = j.at(key);
  if (!v.is_array() || v.size() != 3) fail(at(where, key), "expected [x, y, z]");
  Vec3 r;
  for (int a = 0; a < 3; ++a) {
    if (!v[a].is_number() || !std::isfinite(v[a].get<double>())) fail(at(where, key), "expected finite numbers");
    r[a] = v[a].get<double>();
  }
  return r;
}

std::string text(const json& j, const std::string& where, const std::string& key,
                 const std::string& def, bool required = false) {
  if (!j.contains(key)) {
    if (required) fail(at(where, key), "required");
    return def;
  }
  if (!j.at(key).is_string()) fail(at(where, key), "expected a string");
  return j.at(key).get<std::string>();
}

struct Scene {
  std::string name;
  std::uint64_t seed = 1;
  Settings settings;
  std::int64_t steps = 0;
  MaterialTable materials;
  std::map<std::string, std::unique_ptr<ClumpShape>> templates;
  std::string out_dir = "out";
  std::int64_t every = 0;
  bool vtu = true, contacts = true, csv = false, energy = true;
  bool surface = false;  // output.surface_angle: the free surface's slope across `surface_axis`
  Vec3 surface_axis = Vec3::UnitY();
  json doc;
  fs::path base;
};

int material_index(const Scene& s, const json& j, const std::string& where) {
  const std::string name = text(j, where, "material", "", true);
  const int m = s.materials.find(name);
  if (m < 0) fail(at(where, "material"), "unknown material '" + name + "'");
  return m;
}

Scene parse_doc(json doc, const fs::path& base, const std::string& default_name) {
  Scene s;
  s.doc = std::move(doc);
  if (!s.doc.is_object()) throw SceneError("a scene must be a JSON object");
  s.base = base;
  const json& d = s.doc;
  allow_keys(d, "", {"name", "seed", "dt", "steps", "threads", "gravity", "skin", "max_dt_fraction",
                     "max_velocity", "max_overlap_fraction", "sort_every_rebuilds", "periodic", "materials", "pairs", "default_pair",
                     "templates", "particles", "generators", "walls", "output"});
  s.name = text(d, "", "name", default_name);
  s.seed = static_cast<std::uint64_t>(number(d, "", "seed", 1, 0, 9.007e15));
  s.settings.dt = number(d, "", "dt", 0, 1e-12, 1.0, true);
  s.steps = static_cast<std::int64_t>(number(d, "", "steps", 0, 1, 1e12, true));
  s.settings.threads = static_cast<int>(number(d, "", "threads", omp_get_max_threads(), 1, 1024));
  s.settings.gravity = vec3(d, "", "gravity", Vec3(0, 0, -9.81));
  s.settings.skin = number(d, "", "skin", -1, -1, 10);
  s.settings.max_dt_fraction = number(d, "", "max_dt_fraction", 0.5, 1e-6, 1.0);
  s.settings.max_velocity = number(d, "", "max_velocity", 100, 1e-9, 1e9);
  s.settings.max_overlap_fraction = number(d, "", "max_overlap_fraction", 0.25, 1e-6, 1.0);
  s.settings.sort_every_rebuilds = static_cast<int>(number(d, "", "sort_every_rebuilds", 10, 0, 1e9));

  auto pair_props = [&](const json& p, const std::string& where, bool with_materials) {
    if (with_materials)
      allow_keys(p, where, {"materials", "restitution", "sliding_friction", "rolling_friction", "rolling", "rolling_damping_ratio"});
    else
      allow_keys(p, where, {"restitution", "sliding_friction", "rolling_friction", "rolling", "rolling_damping_ratio"});
    PairProperties pp;
    pp.restitution = number(p, where, "restitution", 0.6, 1e-6, 1.0);
    pp.sliding_friction = number(p, where, "sliding_friction", 0.5, 0, 100);
    pp.rolling_friction = number(p, where, "rolling_friction", 0.0, 0, 100);
    pp.rolling_damping_ratio = number(p, where, "rolling_damping_ratio", 0.0, 0, 10);
    try {
      pp.rolling = rolling_model_from_string(text(p, where, "rolling", "cdt"));
    } catch (const std::invalid_argument& e) {
      fail(at(where, "rolling"), e.what());
    }
    return pp;
  };
  if (d.contains("default_pair")) s.materials.set_default_pair(pair_props(d["default_pair"], "default_pair", false));
  if (!d.contains("materials") || !d["materials"].is_array() || d["materials"].empty())
    fail("materials", "required: a non-empty array");
  for (std::size_t k = 0; k < d["materials"].size(); ++k) {
    const std::string w = "materials[" + std::to_string(k) + "]";
    const json& m = d["materials"][k];
    allow_keys(m, w, {"name", "youngs_modulus", "poisson_ratio", "density"});
    Material mat{text(m, w, "name", "", true), number(m, w, "youngs_modulus", 0, 1.0, 1e13, true),
                 number(m, w, "poisson_ratio", 0, -0.99, 0.499, true), number(m, w, "density", 0, 0, 1e5)};
    if (s.materials.find(mat.name) >= 0) fail(at(w, "name"), "duplicate material '" + mat.name + "'");
    s.materials.add(mat);
  }
  if (d.contains("pairs")) {
    if (!d["pairs"].is_array()) fail("pairs", "expected an array");
    for (std::size_t k = 0; k < d["pairs"].size(); ++k) {
      const std::string w = "pairs[" + std::to_string(k) + "]";
      const json& p = d["pairs"][k];
      const PairProperties pp = pair_props(p, w, true);
      if (!p.contains("materials") || !p["materials"].is_array() || p["materials"].size() != 2)
        fail(at(w, "materials"), "expected two material names");
      int idx[2];
      for (int a = 0; a < 2; ++a) {
        if (!p["materials"][a].is_string()) fail(at(w, "materials"), "expected material names");
        idx[a] = s.materials.find(p["materials"][a].get<std::string>());
        if (idx[a] < 0) fail(at(w, "materials"), "unknown material '" + p["materials"][a].get<std::string>() + "'");
      }
      s.materials.set_pair(idx[0], idx[1], pp);
    }
  }
  if (d.contains("templates")) {
    if (!d["templates"].is_array()) fail("templates", "expected an array");
    for (std::size_t k = 0; k < d["templates"].size(); ++k) {
      const std::string w = "templates[" + std::to_string(k) + "]";
      const json& t = d["templates"][k];
      allow_keys(t, w, {"name", "file", "spheres", "scale"});
      const std::string name = text(t, w, "name", "", true);
      if (name == "sphere") fail(at(w, "name"), "'sphere' is reserved for single spheres");
      const double scale = number(t, w, "scale", 1.0, 1e-9, 1e9);
      std::vector<Vec3> c;
      std::vector<double> r;
      if (t.contains("file")) {
        const fs::path f = s.base / text(t, w, "file", "");
        try {
          ClumpShape sh = read_clump_file(f.string(), name);
          for (std::size_t q = 0; q < sh.centres.size(); ++q) {
            c.push_back(sh.to_input * sh.centres[q] + sh.input_centroid);
            r.push_back(sh.radii[q]);
          }
        } catch (const std::exception& e) {
          fail(at(w, "file"), e.what());
        }
      } else if (t.contains("spheres") && t["spheres"].is_array() && !t["spheres"].empty()) {
        for (std::size_t q = 0; q < t["spheres"].size(); ++q) {
          const json& e = t["spheres"][q];
          const std::string wq = w + ".spheres[" + std::to_string(q) + "]";
          if (!e.is_array() || e.size() != 4) fail(wq, "expected [x, y, z, r]");
          for (int a = 0; a < 4; ++a)
            if (!e[a].is_number()) fail(wq, "expected numbers");
          if (!(e[3].get<double>() > 0)) fail(wq, "radius must be > 0");
          c.emplace_back(e[0].get<double>(), e[1].get<double>(), e[2].get<double>());
          r.push_back(e[3].get<double>());
        }
      } else {
        fail(w, "needs 'file' or a non-empty 'spheres' array");
      }
      for (auto& x : c) x *= scale;
      for (auto& x : r) x *= scale;
      if (s.templates.count(name)) fail(at(w, "name"), "duplicate template '" + name + "'");
      s.templates[name] = std::make_unique<ClumpShape>(make_clump_shape(name, c, r));
    }
  }
  if (d.contains("output")) {
    const json& o = d["output"];
    allow_keys(o, "output", {"dir", "every", "vtu", "contacts", "csv", "energy", "surface_angle"});
    if (o.contains("surface_angle")) {
      const json& a = o["surface_angle"];
      if (!a.is_object()) fail("output.surface_angle", "expected {\"axis\": [x, y, z]}");
      allow_keys(a, "output.surface_angle", {"axis"});
      s.surface_axis = vec3(a, "output.surface_angle", "axis", Vec3::Zero(), true);
      const Vec3 up = -s.settings.gravity.normalized();
      if (!(s.settings.gravity.norm() > 0) || !(s.surface_axis.cross(up).norm() > 1e-9 * s.surface_axis.norm()))
        fail("output.surface_angle.axis", "a horizontal axis (not along gravity, not zero) in a scene with gravity");
      s.surface = true;
    }
    s.out_dir = text(o, "output", "dir", "out");
    s.every = static_cast<std::int64_t>(number(o, "output", "every", 0, 0, 1e12));
    for (auto [key, dst] : {std::pair{"vtu", &s.vtu}, {"contacts", &s.contacts}, {"csv", &s.csv}, {"energy", &s.energy}}) {
      if (!o.contains(key)) continue;
      if (!o[key].is_boolean()) fail(std::string("output.") + key, "expected true or false");
      *dst = o[key].get<bool>();
    }
  }
  return s;
}

Scene parse(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw SceneError("cannot open scene file '" + path + "'");
  json doc;
  try {
    doc = json::parse(in);
  } catch (const json::parse_error& e) {
    throw SceneError(path + ": invalid JSON: " + e.what());
  }
  return parse_doc(std::move(doc), fs::path(path).parent_path(), fs::path(path).stem().string());
}

const ClumpShape* shape_of(const Scene& s, const std::string& name, const std::string& where) {
  if (name == "sphere") return nullptr;
  const auto it = s.templates.find(name);
  if (it == s.templates.end()) fail(where, "unknown template '" + name + "'");
  return it->second.get();
}

void populate(const Scene& s, DemSystem& sys, Rng& rng) {
  const json& d = s.doc;
  if (d.contains("periodic")) {
    if (!d["periodic"].is_array()) fail("periodic", "expected an array of {axis, lo, hi}");
    for (std::size_t k = 0; k < d["periodic"].size(); ++k) {
      const std::string w = "periodic[" + std::to_string(k) + "]";
      const json& j = d["periodic"][k];
      allow_keys(j, w, {"axis", "lo", "hi"});
      const std::string ax = text(j, w, "axis", "", true);
      if (ax != "x" && ax != "y" && ax != "z") fail(at(w, "axis"), "expected \"x\", \"y\" or \"z\"");
      const double lo = number(j, w, "lo", 0, -1e9, 1e9, true), hi = number(j, w, "hi", 0, -1e9, 1e9, true);
      if (!(hi > lo)) fail(at(w, "hi"), "must exceed lo");
      sys.set_periodic(ax[0] - 'x', lo, hi);
    }
  }
  if (d.contains("walls")) {
    if (!d["walls"].is_array()) fail("walls", "expected an array");
    for (std::size_t k = 0; k < d["walls"].size(); ++k) {
      const std::string w = "walls[" + std::to_string(k) + "]";
      const json& j = d["walls"][k];
      const std::string type = text(j, w, "type", "plane");
      if (type == "mesh") {
        allow_keys(j, w, {"type", "file", "material", "velocity", "angular_velocity", "centre", "scale", "translate"});
        TriangleMesh mesh;
        try {
          mesh = read_mesh_file((s.base / text(j, w, "file", "", true)).string());
        } catch (const std::exception& e) {
          fail(at(w, "file"), e.what());
        }
        const double scale = number(j, w, "scale", 1.0, 1e-12, 1e12);
        const Vec3 shift = vec3(j, w, "translate", Vec3::Zero());
        for (Vec3& v : mesh.vertices) v = scale * v + shift;
        Vec3 centroid = Vec3::Zero();
        for (const Vec3& v : mesh.vertices) centroid += v;
        centroid /= static_cast<double>(std::max<std::size_t>(1, mesh.vertices.size()));
        const int id = sys.add_mesh(std::move(mesh), material_index(s, j, w));
        sys.set_mesh_velocity(id, vec3(j, w, "velocity", Vec3::Zero()));
        const Vec3 omega = vec3(j, w, "angular_velocity", Vec3::Zero());
        if (j.contains("centre") && omega.squaredNorm() == 0.0)
          fail(at(w, "centre"), "is the centre of a rotation: give angular_velocity too");
        sys.set_mesh_rotation(id, omega, vec3(j, w, "centre", centroid));
        continue;
      }
      allow_keys(j, w, {"type", "point", "normal", "material", "velocity", "support"});
      if (type != "plane") fail(at(w, "type"), "unknown wall type '" + type + "' (expected plane or mesh)");
      const Vec3 n = vec3(j, w, "normal", Vec3::Zero(), true);
      if (n.norm() == 0.0) fail(at(w, "normal"), "must be non-zero");
      const int id = sys.add_plane(vec3(j, w, "point", Vec3::Zero(), true), n, material_index(s, j, w));
      sys.set_plane_velocity(id, vec3(j, w, "velocity", Vec3::Zero()));
      if (j.contains("support")) {  // a plane on a spring and dashpot (PlaneSupport)
        const std::string ws = at(w, "support");
        const json& sj = j["support"];
        if (!sj.is_object()) fail(ws, "expected {mass, stiffness, damping}");
        if (j.contains("velocity")) fail(ws, "a supported plane moves with its support: give no velocity");
        allow_keys(sj, ws, {"mass", "stiffness", "damping"});
        sys.support_plane(id, {number(sj, ws, "mass", 0, 1e-9, 1e12, true), number(sj, ws, "stiffness", 0, 0, 1e15, true),
                               number(sj, ws, "damping", 0, 0, 1e15)});
      }
    }
  }
  if (d.contains("particles")) {
    if (!d["particles"].is_array()) fail("particles", "expected an array");
    for (std::size_t k = 0; k < d["particles"].size(); ++k) {
      const std::string w = "particles[" + std::to_string(k) + "]";
      const json& j = d["particles"][k];
      allow_keys(j, w, {"template", "radius", "material", "position", "velocity", "angular_velocity", "orientation"});
      const ClumpShape* sh = shape_of(s, text(j, w, "template", "sphere"), at(w, "template"));
      const int m = material_index(s, j, w);
      const Vec3 x = vec3(j, w, "position", Vec3::Zero(), true);
      const Vec3 v = vec3(j, w, "velocity", Vec3::Zero());
      const Vec3 om = vec3(j, w, "angular_velocity", Vec3::Zero());
      if (!sh) {
        sys.add_sphere(x, number(j, w, "radius", 0, 1e-9, 1e3, true), m, v, om);
      } else {
        Quat q = Quat::Identity();
        if (j.contains("orientation")) {
          const json& o = j["orientation"];
          if (!o.is_array() || o.size() != 4 || !o[0].is_number() || !o[1].is_number() || !o[2].is_number() || !o[3].is_number())
            fail(at(w, "orientation"), "expected a quaternion [w, x, y, z]");
          q = Quat(o[0].get<double>(), o[1].get<double>(), o[2].get<double>(), o[3].get<double>());
          if (q.norm() == 0.0) fail(at(w, "orientation"), "must be non-zero");
        }
        sys.add_clump(*sh, m, x, q, v, om);
      }
    }
  }
  if (d.contains("generators")) {
    if (!d["generators"].is_array()) fail("generators", "expected an array");
    for (std::size_t k = 0; k < d["generators"].size(); ++k) {
      const std::string w = "generators[" + std::to_string(k) + "]";
      const json& j = d["generators"][k];
      const std::string type = text(j, w, "type", "random_box");
      if (type == "lattice") {
        // Spheres of one radius on a simple cubic lattice touching each other: counts [nx, ny,
        // nz] from `origin` (the first sphere's centre), spacing 2 r unless `spacing` is given.
        allow_keys(j, w, {"type", "radius", "material", "origin", "counts", "spacing", "velocity"});
        const double r = number(j, w, "radius", 0, 1e-9, 1e3, true);
        const double h = number(j, w, "spacing", 2 * r, 2 * r * (1 - 1e-12), 1e3);
        const int m = material_index(s, j, w);
        const Vec3 o = vec3(j, w, "origin", Vec3::Zero(), true);
        const Vec3 v = vec3(j, w, "velocity", Vec3::Zero());
        if (!j.contains("counts") || !j["counts"].is_array() || j["counts"].size() != 3) fail(at(w, "counts"), "expected [nx, ny, nz]");
        int n[3];
        for (int a = 0; a < 3; ++a) {
          const json& c = j["counts"][a];
          if (!c.is_number_integer() || c.get<long long>() < 1 || c.get<long long>() > 100000)
            fail(at(w, "counts[" + std::to_string(a) + "]"), "expected an integer from 1 to 100000");
          n[a] = c.get<int>();
        }
        if (static_cast<double>(n[0]) * n[1] * n[2] > 1e8) fail(at(w, "counts"), "more than 1e8 spheres");
        for (int k = 0; k < n[2]; ++k)
          for (int i = 0; i < n[0]; ++i)
            for (int jj = 0; jj < n[1]; ++jj) sys.add_sphere(o + h * Vec3(i, jj, k), r, m, v);
        continue;
      }
      allow_keys(j, w, {"type", "count", "templates", "radius", "material", "box", "velocity", "max_attempts"});
      if (type != "random_box") fail(at(w, "type"), "unknown generator '" + type + "' (expected random_box or lattice)");
      const int count = static_cast<int>(number(j, w, "count", 0, 1, 1e8, true));
      const int m = material_index(s, j, w);
      if (!j.contains("box") || !j["box"].is_array() || j["box"].size() != 2) fail(at(w, "box"), "expected [[x0,y0,z0],[x1,y1,z1]]");
      PackRequest req;
      const json box{{"lo", j["box"][0]}, {"hi", j["box"][1]}};
      req.lo = vec3(box, at(w, "box"), "lo", Vec3::Zero(), true);
      req.hi = vec3(box, at(w, "box"), "hi", Vec3::Zero(), true);
      if ((req.hi - req.lo).minCoeff() <= 0.0) fail(at(w, "box"), "upper corner must exceed the lower one");
      req.velocity = vec3(j, w, "velocity", Vec3::Zero());
      req.max_attempts = static_cast<int>(number(j, w, "max_attempts", 200, 1, 1e6));
      // Number fractions per template ("sphere" uses `radius`).
      std::vector<std::pair<const ClumpShape*, double>> mix;
      if (j.contains("templates")) {
        if (!j["templates"].is_object() || j["templates"].empty()) fail(at(w, "templates"), "expected {name: number fraction}");
        for (const auto& [name, frac] : j["templates"].items()) {
          if (!frac.is_number() || !(frac.get<double>() > 0)) fail(at(w, "templates." + name), "expected a fraction > 0");
          mix.emplace_back(shape_of(s, name, at(w, "templates." + name)), frac.get<double>());
        }
      } else {
        mix.emplace_back(nullptr, 1.0);
      }
      const double radius = number(j, w, "radius", 0, 0, 1e3);
      for (const auto& [sh, f] : mix)
        if (!sh && !(radius > 0)) fail(at(w, "radius"), "required (> 0) for template 'sphere'");
      double total = 0;
      for (const auto& mf : mix) total += mf.second;
      std::vector<PackItem> items;
      for (int c = 0; c < count; ++c) {
        double u = rng.uniform() * total;
        std::size_t pick = 0;
        while (pick + 1 < mix.size() && u >= mix[pick].second) u -= mix[pick++].second;
        items.push_back({mix[pick].first, radius, m});
      }
      std::stable_sort(items.begin(), items.end(), [](const PackItem& a, const PackItem& b) {
        return (a.shape ? a.shape->bounding_radius : a.radius) > (b.shape ? b.shape->bounding_radius : b.radius);
      });
      const PackResult r = random_pack(sys, items, req, rng);
      if (r.failed > 0)
        fail(w, std::to_string(r.failed) + " of " + std::to_string(count) +
                    " particles found no free place in the box; enlarge the box or lower count");
    }
  }
  if (sys.body_count() == 0) fail("particles", "the scene has no particles (give 'particles' or 'generators')");
}

std::string energy_header() {
  std::string h;
  for (const SeriesColumn& c : sample_columns())
    h += (h.empty() ? "" : ",") + c.name + (c.unit == "1" ? "" : "_" + c.unit);
  return h + "\n";
}

std::string energy_row(const DemSystem& sys) {
  std::ostringstream os;
  os.precision(17);  // round-trips: the run file is built from these rows
  const std::vector<double> r = sample_row(sys);
  for (std::size_t k = 0; k < r.size(); ++k) os << (k ? "," : "") << r[k];
  os << "\n";
  return os.str();
}

void write_particles_csv(const DemSystem& sys, const std::string& path) {
  std::ostringstream os;
  os.precision(10);
  os << "sphere,body,radius_m,x_m,y_m,z_m,vx_m_s,vy_m_s,vz_m_s,fx_N,fy_N,fz_N\n";
  for (int s = 0; s < sys.sphere_count(); ++s) {
    const Vec3 &x = sys.sphere_position(s), &v = sys.sphere_velocity(s), &f = sys.sphere_force(s);
    os << s << "," << sys.sphere_body(s) << "," << sys.sphere_radius(s) << "," << x.x() << ","
       << x.y() << "," << x.z() << "," << v.x() << "," << v.y() << "," << v.z() << "," << f.x()
       << "," << f.y() << "," << f.z() << "\n";
  }
  write_file_atomic(path, os.str());
}

}  // namespace

namespace {
// First step: checks the time step against the Rayleigh step and builds the neighbour list.
void first_step(DemSystem& sys) {
  try {
    sys.step();
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    throw SceneError((m.rfind("periodic", 0) == 0 ? "periodic: " : "dt: ") + m);
  } catch (const BlowUpError& e) {
    // At the first step the cause is the scene's initial state (a wall through the particles,
    // particles placed into each other), not the run.
    const std::string m = e.what();
    throw SceneError((m.find("wall") != std::string::npos ? "walls: " : "generators: ") + std::string("the initial state does not run: ") + m);
  }
}
}  // namespace

namespace {
std::atomic<bool> g_stop{false};
}  // namespace

void request_stop() { g_stop.store(true); }
bool stop_requested() { return g_stop.load(); }
void clear_stop_request() { g_stop.store(false); }

namespace {

// The surface is seen across the axis: it must not run along a periodic direction, where the
// positions wrap round and the surface has no edges.
void check_surface_axis(const Scene& s, const DemSystem& sys) {
  if (!s.surface) return;
  const Vec3 h = s.surface_axis.cross(-s.settings.gravity.normalized()).normalized();
  for (int a = 0; a < 3; ++a)
    if (sys.periodic(a) && std::abs(h[a]) > 1e-9)
      fail("output.surface_angle.axis", std::string("the surface is seen across ") + "xyz"[a] +
                                            ", which is periodic: choose the axis along the periodic direction");
}

SceneInfo validate(const Scene& s) {
  DemSystem sys(s.materials, s.settings);
  Rng rng(s.seed);
  populate(s, sys, rng);
  check_surface_axis(s, sys);
  first_step(sys);
  return {s.name, s.steps, sys.body_count(), sys.sphere_count(), s.settings.dt, sys.rayleigh_time_step()};
}

// Keeps the rows of a time-series CSV up to time t (a restart continues from its checkpoint;
// rows written after it by a killed run would otherwise appear twice).
void truncate_csv_after(const fs::path& file, double t) {
  std::ifstream in(file);
  if (!in) return;
  std::string line, kept;
  bool header = true;
  while (std::getline(in, line)) {
    if (!header && std::stod(line) > t * (1.0 + 1e-12)) break;
    kept += line + "\n";
    header = false;
  }
  in.close();
  write_file_atomic(file.string(), kept);
}

SceneSummary run(Scene s, const SceneRunOptions& opts);

}  // namespace

SceneInfo validate_scene_file(const std::string& path) { return validate(parse(path)); }

std::vector<SeriesColumn> sample_columns() {
  return {{"time", "s"},
          {"kinetic_translational", "J"},
          {"kinetic_rotational", "J"},
          {"gravitational", "J"},
          {"elastic_normal", "J"},
          {"elastic_tangential", "J"},
          {"elastic_rolling", "J"},
          {"dissipated", "J"},
          {"external_work", "J"},
          {"model_work", "J"},
          {"contacts_sphere_sphere", "1"},
          {"contacts_sphere_wall", "1"},
          {"max_overlap_fraction", "1"}};
}

std::vector<double> sample_row(const DemSystem& sys) {
  const EnergyReport e = sys.energy();
  const ContactStats c = sys.contact_stats();
  return {sys.time(), e.kinetic_translational, e.kinetic_rotational, e.gravitational,
          e.elastic_normal, e.elastic_tangential, e.elastic_rolling, e.dissipated,
          e.external_work, e.model_work, static_cast<double>(c.sphere_sphere),
          static_cast<double>(c.sphere_wall), c.max_overlap_fraction};
}

SceneInfo validate_scene(const json& doc, const std::string& base_dir) {
  return validate(parse_doc(doc, base_dir, "scene"));
}

json summary_figures(const SceneSummary& s) {
  json j{{"bodies", s.bodies},
              {"spheres", s.spheres},
              {"steps", s.steps},
              {"dt_s", s.dt},
              {"rayleigh_dt_s", s.rayleigh_dt},
              {"sim_time_s", s.sim_time},
              {"kinetic_energy_J", s.energy.kinetic_translational + s.energy.kinetic_rotational},
              {"dissipated_J", s.energy.dissipated},
              {"contacts_per_sphere", s.contacts.mean_contacts_per_sphere},
              {"max_overlap_fraction", s.contacts.max_overlap_fraction}};
  if (s.surface_angle)
    j["surface_angle"] = s.surface_angle_samples > 0 ? json{{"mean_deg", s.surface_angle_mean_deg},
                                                            {"sd_deg", s.surface_angle_sd_deg},
                                                            {"samples", s.surface_angle_samples},
                                                            {"samples_without_angle", s.surface_angle_second_half - s.surface_angle_samples},
                                                            {"over", "the samples of the run's second half"}}
                                                     : json();  // no sample had bins enough to fit
  return j;
}

BuiltScene build_scene(const json& doc, const std::string& base_dir) {
  const Scene s = parse_doc(doc, base_dir, "scene");
  BuiltScene b;
  b.system = std::make_unique<DemSystem>(s.materials, s.settings);
  Rng rng(s.seed);
  populate(s, *b.system, rng);
  b.info = {s.name, s.steps, b.system->body_count(), b.system->sphere_count(), s.settings.dt, b.system->rayleigh_time_step()};
  return b;
}

SceneSummary run_scene_file(const std::string& path, const SceneRunOptions& opts) {
  return run(parse(path), opts);
}

SceneSummary run_scene(const json& doc, const std::string& base_dir, const SceneRunOptions& opts) {
  return run(parse_doc(doc, base_dir, "scene"), opts);
}

namespace {

SceneSummary run(Scene s, const SceneRunOptions& opts) {
  if (opts.threads > 0) s.settings.threads = opts.threads;
  if (opts.steps >= 0) s.steps = opts.steps;
  DemSystem sys(s.materials, s.settings);
  Rng rng(s.seed);
  populate(s, sys, rng);
  check_surface_axis(s, sys);
  SceneSummary sum;
  sum.name = s.name;
  sum.bodies = sys.body_count();
  sum.spheres = sys.sphere_count();
  sum.dt = s.settings.dt;
  sum.rayleigh_dt = sys.rayleigh_time_step();
  const auto t0 = std::chrono::steady_clock::now();
  const std::int64_t every = s.every > 0 ? s.every : std::max<std::int64_t>(1, s.steps / 20);
  if (opts.restart.empty()) {
    first_step(sys);  // refuses a bad dt before anything is written; counts toward the steps
  } else {
    try {
      sys.read_checkpoint(opts.restart);
    } catch (const std::runtime_error& e) {
      throw SceneError(std::string("restart: ") + e.what());
    }
  }
  const fs::path out = opts.out_dir.empty() ? fs::path(s.out_dir) : fs::path(opts.out_dir);
  const FolderLock out_lock(out.string());  // two runs never write one folder (creates it)
  sum.out_dir = out.string();
  const std::string ckpt = opts.checkpoint.empty() ? (out / "checkpoint.bin").string() : opts.checkpoint;
  // The checkpoint file is held too (PARENT/.NAME.lock, wherever it lies), so that two runs told
  // to write one file, through --out or --checkpoint, never interleave their checkpoints.
  fs::create_directories(fs::absolute(ckpt).parent_path());
  const FolderLock ckpt_lock = FolderLock::beside(ckpt);
  PvdCollection pvd_p((out / "particles.pvd").string()), pvd_c((out / "contacts.pvd").string());
  std::vector<PvdCollection> pvd_m;
  for (int m = 0; m < sys.mesh_count(); ++m) pvd_m.emplace_back((out / ("mesh" + std::to_string(m) + ".pvd")).string());
  std::ofstream energy;
  if (s.energy) {
    if (opts.restart.empty()) {
      energy.open(out / "energy.csv");
      energy << energy_header();
    } else {
      truncate_csv_after(out / "energy.csv", sys.time());
      energy.open(out / "energy.csv", std::ios::app);
    }
  }
  std::ofstream surface;
  if (s.surface) {
    if (opts.restart.empty()) {
      surface.open(out / "surface_angle.csv");
      surface << "time_s,angle_deg,slope,bins,rms_m\n";
    } else {
      const bool had = fs::exists(out / "surface_angle.csv");  // a restart into a fresh folder starts the file
      truncate_csv_after(out / "surface_angle.csv", sys.time());
      surface.open(out / "surface_angle.csv", std::ios::app);
      if (!had) surface << "time_s,angle_deg,slope,bins,rms_m\n";
    }
  }
  int frame = 0;
  if (!opts.restart.empty()) {
    // Frames written before the checkpoint: at step 1 and every `every` steps after.
    frame = 1 + static_cast<int>(sys.step_count() / every);
    char name[64];
    for (int f = 0; f < frame; ++f) {
      const double t = (f == 0 ? 1 : f * every) * s.settings.dt;
      std::snprintf(name, sizeof name, "particles_%05d.vtu", f);
      if (s.vtu) pvd_p.add(t, name);
      std::snprintf(name, sizeof name, "contacts_%05d.vtu", f);
      if (s.contacts) pvd_c.add(t, name);
      for (int m = 0; m < sys.mesh_count() && s.vtu; ++m) {
        std::snprintf(name, sizeof name, "mesh%d_%05d.vtu", m, f);
        pvd_m[m].add(t, name);
      }
    }
  }
  auto snapshot = [&] {
    char name[64];
    if (s.vtu) {
      std::snprintf(name, sizeof name, "particles_%05d.vtu", frame);
      write_particles_vtu(sys, (out / name).string());
      pvd_p.add(sys.time(), name);
      sum.files.push_back((out / name).string());
    }
    if (s.contacts) {
      std::snprintf(name, sizeof name, "contacts_%05d.vtu", frame);
      write_contacts_vtu(sys, (out / name).string());
      pvd_c.add(sys.time(), name);
      sum.files.push_back((out / name).string());
    }
    for (int m = 0; m < sys.mesh_count() && s.vtu; ++m) {
      std::snprintf(name, sizeof name, "mesh%d_%05d.vtu", m, frame);
      write_mesh_vtu(sys, m, (out / name).string());
      pvd_m[m].add(sys.time(), name);
      sum.files.push_back((out / name).string());
    }
    if (s.energy) energy << energy_row(sys) << std::flush;
    if (s.surface) {
      const SurfaceAngle a = free_surface_angle(sys, s.surface_axis);
      char row[160];
      std::snprintf(row, sizeof row, "%.17g,%.17g,%.17g,%d,%.17g\n", sys.time(), a.ok ? a.angle_deg : std::nan(""),
                    a.ok ? a.slope : std::nan(""), a.bins, a.ok ? a.rms_m : std::nan(""));
      surface << row << std::flush;
    }
    if (opts.on_sample) opts.on_sample(sys);
    ++frame;
  };
  if (opts.restart.empty()) snapshot();
  Progress progress("dem " + s.name, s.steps, opts.quiet);
  while (sys.step_count() < s.steps) {
    // The sphere pairs' forces are written only with the contact networks of a snapshot.
    const std::int64_t next = sys.step_count() + 1;
    const bool snapshot_due = next % every == 0 || next == s.steps;
    sys.keep_contact_forces(s.contacts && snapshot_due);
    sys.step();
    sys.keep_contact_forces(true);
    if (snapshot_due) snapshot();
    progress.update(sys.step_count(), sys.time());
    if (opts.on_progress) opts.on_progress(sys.step_count(), s.steps, sys.time());
    const bool periodic_ckpt = opts.checkpoint_every > 0 && sys.step_count() % opts.checkpoint_every == 0;
    if (periodic_ckpt || stop_requested()) {
      sys.write_checkpoint(ckpt);
      sum.checkpoint = ckpt;
      if (stop_requested() && sys.step_count() < s.steps) {
        sum.checkpointed = true;
        break;
      }
    }
  }
  progress.finish();
  sum.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (s.csv) {
    write_particles_csv(sys, (out / "particles.csv").string());
    sum.files.push_back((out / "particles.csv").string());
  }
  if (s.vtu) sum.files.push_back((out / "particles.pvd").string());
  if (s.contacts) sum.files.push_back((out / "contacts.pvd").string());
  if (s.energy) sum.files.push_back((out / "energy.csv").string());
  if (s.surface) {
    surface.close();
    sum.surface_angle = true;
    sum.files.push_back((out / "surface_angle.csv").string());
    // The dynamic angle: the mean of the samples over the run's second half (a drum reaches its
    // steady avalanching after a start-up), read back from the file so that a restarted run
    // counts the samples written before its restart too.
    std::ifstream in(out / "surface_angle.csv");
    std::string line;
    std::getline(in, line);
    std::vector<std::pair<double, double>> rows;
    while (std::getline(in, line)) {
      double t = 0, a = 0;
      if (std::sscanf(line.c_str(), "%lf,%lf", &t, &a) == 2) rows.emplace_back(t, a);
    }
    double sumA = 0, sumA2 = 0;
    for (const auto& [t, a] : rows)
      if (t >= 0.5 * sys.time()) {
        ++sum.surface_angle_second_half;
        if (std::isfinite(a)) ++sum.surface_angle_samples, sumA += a, sumA2 += a * a;
      }
    if (sum.surface_angle_samples > 0) {
      const double k = sum.surface_angle_samples;
      sum.surface_angle_mean_deg = sumA / k;
      sum.surface_angle_sd_deg = k > 1 ? std::sqrt(std::max(0.0, (sumA2 - sumA * sumA / k) / (k - 1))) : 0.0;
    }
  }
  sum.steps = sys.step_count();
  sum.sim_time = sys.time();
  sum.energy = sys.energy();
  sum.contacts = sys.contact_stats();
  return sum;
}

}  // namespace

}  // namespace bedtwin::dem
