#include "solver/coupling/scene.h"

#include "solver/dem/resume_journal.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>

#include "solver/common/atomic_file.h"
#include "solver/bed/builder.h"
#include "solver/coupling/coupled.h"
#include "solver/coupling/rails.h"
#include "solver/coupling/set_aside.h"
#include "solver/dem/mesh.h"
#include "solver/dem/scene.h"
#include "solver/dem/vtk_writer.h"
#include "solver/loading/actuator.h"
#include "solver/mfbd/pad.h"
#include "solver/probes/probes.h"
#include "solver/mfbd/vtk.h"

namespace bedtwin::coupling {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

[[noreturn]] void fail(const std::string& key, const std::string& what) { throw CoupledSceneError(key + ": " + what); }

void allow(const json& j, const std::string& where, std::initializer_list<const char*> keys) {
  if (!j.is_object()) fail(where, "expected an object");
  for (const auto& [k, v] : j.items()) {
    bool ok = false;
    for (const char* a : keys) ok = ok || k == a;
    if (!ok) fail(where.empty() ? k : where + "." + k, "unknown key");
  }
}

double num(const json& j, const std::string& where, const char* key, double def, double lo, double hi, bool required = false) {
  const std::string k = where.empty() ? key : where + "." + key;
  if (!j.contains(key)) {
    if (required) fail(k, "missing");
    return def;
  }
  if (!j[key].is_number()) fail(k, "expected a number");
  const double v = j[key].get<double>();
  if (!std::isfinite(v) || v < lo || v > hi) fail(k, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  return v;
}

std::string fmt_digits(double v, int digits) {
  std::ostringstream os;
  os.precision(digits);
  os << v;
  return os.str();
}
std::string fmt17(double v) { return fmt_digits(v, 17); }
std::string fmt_g(double v) { return fmt_digits(v, 4); }

}  // namespace

double CoupledSummary::interface_mismatch() const {
  const double big = std::max(std::abs(work_dem), std::abs(work_fe));
  return big > 0 ? std::abs(work_dem - work_fe) / big : 0.0;
}

namespace {
double exchange_error(double work_dem, double work_fe, double exchanged) {
  if (!std::isfinite(work_dem) || !std::isfinite(work_fe) || !std::isfinite(exchanged)) return std::nan("");
  const double scale = std::max({std::abs(work_dem), std::abs(work_fe), exchanged});
  return scale > 0 ? std::abs(work_dem - work_fe) / scale : 0.0;
}

// The warning for an exchange error `err`; `detail` says what it was measured from.
std::vector<std::string> error_warnings(double err, const std::string& detail) {
  if (!std::isfinite(err)) return {"the interface works are not finite (" + detail + "): the run is not to be trusted"};
  if (!(err > kChatterExchangeError)) return {};
  std::ostringstream os;
  os.precision(3);
  os << "the interface works are " << 100 * err << " % apart (" << detail << "; sound: within " << 100 * kChatterExchangeError
     << " %): the exchange chatters and the sleeper's acceleration and settlement are not the model's; "
        "use sleeper.pad.model \"springs\", a larger pad loss factor or fewer DEM steps per MFBD step (docs/coupled-scene.md)";
  return {os.str()};
}

std::vector<std::string> exchange_warnings(double work_dem, double work_fe, double exchanged) {
  std::ostringstream os;
  os.precision(3);
  os << "DEM side " << work_dem << " J, MFBD side " << work_fe << " J";
  if (exchanged > 0) os << ", of " << exchanged << " J exchanged";
  return error_warnings(exchange_error(work_dem, work_fe, exchanged), os.str());
}
}  // namespace

double CoupledSummary::interface_exchange_error() const { return exchange_error(work_dem, work_fe, work_exchanged); }

std::vector<std::string> CoupledSummary::warnings() const {
  std::vector<std::string> w = setup_warnings;
  for (std::string& x : exchange_warnings(work_dem, work_fe, work_exchanged)) w.push_back(std::move(x));
  // The other flexible sleepers' exchanges, each named.
  for (const auto& sl : sleepers.is_array() ? sleepers : json::array()) {
    if (!sl.value("main", false))
      for (const std::string& x : exchange_warnings(sl.value("interface_work_dem_J", 0.0), sl.value("interface_work_fe_J", 0.0),
                                                    sl.value("interface_work_exchanged_J", 0.0)))
        w.push_back("sleeper " + std::to_string(sl.value("sleeper", 0)) + ": " + x);
  }
  if (builds.size() > 1) {
    std::string list;
    for (const std::string& b : builds) list += (list.empty() ? "" : ", ") + b;
    w.push_back("the run was resumed by another build than the one that began it (" + list +
                "): its results are not those of one build");
  }
  return w;
}

std::vector<std::string> summary_warnings(const json& s) {
  if (s.contains("warnings") && s["warnings"].is_array()) return s["warnings"].get<std::vector<std::string>>();
  // A number, or NaN for a missing or null one (a non-finite work is written as null).
  auto num = [&](const char* k) { return s.contains(k) && s[k].is_number() ? s[k].get<double>() : std::nan(""); };
  const double wd = num("interface_work_dem_J"), wf = num("interface_work_fe_J"), ex = num("interface_work_exchanged_J");
  if (!s.contains("interface_work_dem_J") && !s.contains("interface_work_fe_J")) {
    // A trimmed summary with the net mismatch only.
    if (!s.contains("interface_work_mismatch")) return {};
    return error_warnings(num("interface_work_mismatch"), "the net works' mismatch");
  }
  return exchange_warnings(wd, wf, std::isfinite(ex) ? ex : 0.0);
}

json CoupledSummary::to_json() const {
  const double wall = wall_dem + wall_fe + wall_transfer;
  return json{{"name", name},
              {"spheres", spheres},
              {"bodies", bodies},
              {"fe_nodes", fe_nodes},
              {"fe_elements", fe_elements},
              {"settle_steps", settle_steps},
              {"coupling_steps", coupling_steps},
              {"substeps", substeps},
              {"dem_dt_s", dem_dt},
              {"fe_dt_s", fe_dt},
              {"sim_time_s", sim_time},
              {"sleeper_mass_kg", sleeper_mass},
              {"final_settlement_m", final_settlement},
              {"peak_acceleration_m_s2", peak_acceleration},
              {"mean_bed_reaction_N", mean_reaction},
              {"mean_load_N", mean_load},
              {"interface_work_dem_J", work_dem},
              {"interface_work_fe_J", work_fe},
              // |W_dem − W_fe| over the larger: the two sides of the staggered exchange should agree
              // (a few per cent); far apart, the exchange is unstable (chatter) at this ratio.
              {"interface_work_mismatch", interface_mismatch()},
              {"interface_work_exchanged_J", work_exchanged},
              {"interface_exchange_error", interface_exchange_error()},
              {"interface_refactorisations", refactorisations},
              {"interface_solver_iterations_per_step", solver_iterations},
              {"interface_solver", interface_solver},
              {"mfbd_body", mfbd_modes > 0 ? json{{"reduction", "modal with static correction"}, {"modes", mfbd_modes},
                                                  {"highest_mode_hz", mfbd_highest_mode_hz}, {"static_correction_columns", mfbd_columns},
                                                  {"spread_load_shapes", mfbd_spread_shapes}}
                                           : json{{"reduction", "none"}}},
              {"interface_direct_steps", direct_steps},
              {"interface_direct_dofs", {{"mean", direct_dofs_mean}, {"max", direct_dofs_max}}},
              {"interface_direct_fallbacks", direct_fallbacks},
              {"warnings", warnings()},
              {"sleepers", sleepers},
              {"rails", rails},
              {"wall_settle_s", wall_settle},
              {"bed_fastest_speed_under_sleeper_m_s", bed_fastest_speed},
              {"critical_mfbd_dt_s", critical_fe_dt},
              {"max_stable_substeps", max_stable_substeps},
              {"stability_limited_by", stability_limited_by},
              {"sleeper_bottom_start_z_m", placed_at},
              {"stones_set_aside", stones_set_aside},
              {"builds", builds},
              {"wall_split", {{"dem_s", wall_dem}, {"mfbd_s", wall_fe}, {"coupling_s", wall_transfer},
                              {"mfbd_and_coupling_fraction", wall > 0 ? (wall_fe + wall_transfer) / wall : 0.0}}},
              {"saved_bed", saved_bed.empty() ? json() : json{{"folder", saved_bed}, {"bed_json_hash", saved_bed_hash}}},
              {"load_share", load_share},
              {"sleeper_contacts", {{"max", contacts_max}, {"mean", contacts_mean}}},
              {"peaks_after_s", peaks_after},
              {"peak_acceleration_after_m_s2", peak_acceleration_after},
              {"program", program},
              {"points", points},
              {"forces_by_depth_at_peak_load", forces_at_peak},
              {"subgrade", subgrade},
              {"files", files}};
}

std::vector<std::pair<std::string, std::string>> coupled_series_columns() {
  return {{"time", "s"},           {"sleeper_settlement", "m"}, {"sleeper_acceleration", "m/s^2"},
          {"actuator_load", "N"},  {"bed_reaction", "N"},       {"sleeper_contacts", "1"},
          {"interface_work_dem", "J"}, {"interface_work_fe", "J"}};
}

CoupledSummary run_coupled_scene(const json& doc, const std::string& base_dir, const CoupledRunOptions& o) {
  using Clock = std::chrono::steady_clock;
  allow(doc, "", {"name", "description", "bed", "sleeper", "load", "loading", "coupling", "output", "subgrade", "points", "rails"});
  if (!doc.contains("bed")) fail("bed", "missing (a DEM scene, docs/scene-format.md)");
  if (!doc.contains("sleeper")) fail("sleeper", "missing");
  if (!doc.contains("load") && !doc.contains("loading"))
    fail("load", "missing (or \"loading\": a bench loading program, docs/loading.md)");
  if (!doc.contains("coupling")) fail("coupling", "missing");
  CoupledSummary sum;
  sum.name = doc.value("name", std::string("coupled"));

  // The sleeper.
  const json& sj = doc["sleeper"];
  allow(sj, "sleeper", {"geometry", "mesh", "centre", "gap", "material", "dem_material", "pad", "damping", "guided"});
  mfbd::SleeperGeometry g;
  if (sj.contains("geometry")) {
    const json& gj = sj["geometry"];
    allow(gj, "sleeper.geometry", {"length", "rail_seat_x", "height_rail_seat", "height_centre", "bottom_width_rail_seat",
                                   "bottom_width_centre", "top_width_rail_seat", "top_width_centre"});
    for (auto [k, dst] : {std::pair{"length", &g.length}, {"rail_seat_x", &g.rail_seat_x}, {"height_rail_seat", &g.height_rail_seat},
                          {"height_centre", &g.height_centre}, {"bottom_width_rail_seat", &g.bottom_width_rail_seat},
                          {"bottom_width_centre", &g.bottom_width_centre}, {"top_width_rail_seat", &g.top_width_rail_seat},
                          {"top_width_centre", &g.top_width_centre}})
      *dst = num(gj, "sleeper.geometry", k, *dst, 1e-3, 10.0);
  }
  if (sj.contains("mesh")) {
    const json& m = sj["mesh"];
    if (!m.is_array() || m.size() != 3) fail("sleeper.mesh", "expected [nx, ny, nz]");
    int* dst[3] = {&g.nx, &g.ny, &g.nz};
    for (int k = 0; k < 3; ++k) {
      if (!m[k].is_number_integer() || m[k].get<int>() < 1 || m[k].get<int>() > 400)
        fail("sleeper.mesh[" + std::to_string(k) + "]", "expected an integer from 1 to 400");
      *dst[k] = m[k].get<int>();
    }
    if (g.nx < 2) fail("sleeper.mesh[0]", "at least 2 elements along the sleeper");
  }
  double cx = 0, cy = 0;
  if (sj.contains("centre")) {
    const json& c = sj["centre"];
    if (!c.is_array() || c.size() != 2 || !c[0].is_number() || !c[1].is_number()) fail("sleeper.centre", "expected [x, y]");
    cx = c[0].get<double>();
    cy = c[1].get<double>();
  }
  const double gap = num(sj, "sleeper", "gap", 0.002, 0.0, 0.5);
  mfbd::Elastic concrete;
  if (sj.contains("material")) {
    const json& mj = sj["material"];
    allow(mj, "sleeper.material", {"youngs_modulus", "poisson_ratio", "density"});
    concrete.youngs_modulus = num(mj, "sleeper.material", "youngs_modulus", concrete.youngs_modulus, 1e6, 1e13);
    concrete.poisson_ratio = num(mj, "sleeper.material", "poisson_ratio", concrete.poisson_ratio, 0.0, 0.49);
    concrete.density = num(mj, "sleeper.material", "density", concrete.density, 1.0, 2e4);
  }
  // A saved bed (bedtwin bed build) instead of a DEM scene: the flexible sleeper replaces one of
  // its rigid sleepers, where it stood, with that sleeper's shape and mass.
  const json& bj = doc["bed"];
  const bool from_saved = bj.is_object() && (bj.contains("saved") || bj.contains("bed_job"));
  if (from_saved && !bj.contains("saved"))
    fail("bed.bed_job", "names a bed job for the server, which fills in bed.saved; run locally, name the folder with bed.saved");
  if (from_saved) {
    for (const char* k : {"geometry", "centre", "gap"})
      if (sj.contains(k)) fail(std::string("sleeper.") + k, "a saved bed fixes the sleeper's shape and place (its rigid sleeper's)");
  } else if (!sj.contains("dem_material") || !sj["dem_material"].is_string()) {
    fail("sleeper.dem_material", "expected the name of a bed material");
  }
  if (sj.contains("dem_material") && !sj["dem_material"].is_string()) fail("sleeper.dem_material", "expected the name of a bed material");
  const bool density_given = sj.contains("material") && sj["material"].contains("density");
  std::string pad_model = "none";
  mfbd::PadSpec pad;
  // The pad's own damping: loss factor η [literature: PU pads 0.1–0.25] matched at a reference
  // frequency by stiffness-proportional damping of the pad alone, β = η / (2π f_ref).
  double pad_loss = 0.2, pad_loss_hz = 100.0;
  if (sj.contains("pad")) {
    const json& pj = sj["pad"];
    allow(pj, "sleeper.pad", {"model", "stiffness", "thickness", "poisson_ratio", "density", "loss_factor", "loss_reference_Hz"});
    if (pj.contains("model")) {
      if (!pj["model"].is_string()) fail("sleeper.pad.model", "expected \"none\", \"hex8\" or \"springs\"");
      pad_model = pj["model"].get<std::string>();
      if (pad_model != "none" && pad_model != "hex8" && pad_model != "springs")
        fail("sleeper.pad.model", "'" + pad_model + "' is not a pad model (accepted: none, hex8, springs)");
    }
    pad.stiffness = num(pj, "sleeper.pad", "stiffness", pad.stiffness, 1e5, 1e11);
    pad.thickness = num(pj, "sleeper.pad", "thickness", pad.thickness, 1e-3, 0.1);
    pad.poisson_ratio = num(pj, "sleeper.pad", "poisson_ratio", pad.poisson_ratio, 0.0, 0.49);
    pad.density = num(pj, "sleeper.pad", "density", pad.density, 1.0, 2e4);
    pad_loss = num(pj, "sleeper.pad", "loss_factor", pad_loss, 0.0, 2.0);
    pad_loss_hz = num(pj, "sleeper.pad", "loss_reference_Hz", pad_loss_hz, 1.0, 1e5);
  }
  CouplingOptions co;
  if (sj.contains("damping")) {
    const json& dj = sj["damping"];
    allow(dj, "sleeper.damping", {"rayleigh_alpha", "rayleigh_beta"});
    co.rayleigh_alpha = num(dj, "sleeper.damping", "rayleigh_alpha", 0.0, 0.0, 1e6);
    co.rayleigh_beta = num(dj, "sleeper.damping", "rayleigh_beta", 0.0, 0.0, 1.0);
  }
  bool guided = true;
  if (sj.contains("guided")) {
    if (!sj["guided"].is_boolean()) fail("sleeper.guided", "expected true or false");
    guided = sj["guided"].get<bool>();
  }

  // The load on the two rail seats: F(t) = ½ A0 [sin(2π f t + φ) + 1] (Eq. 11); or a bench
  // loading program (stages, F3–F5), of which the sleeper carries its actuator's force.
  const json lj = doc.contains("load") ? doc["load"] : json::object();
  std::optional<loading::LoadingProgram> program;
  if (doc.contains("loading")) {
    allow(lj, "load", {"plate_half_length", "gain", "lag"});  // the program gives the force
    try {
      program = loading::parse_loading(doc["loading"], "loading");
    } catch (const loading::LoadingError& e) {
      throw CoupledSceneError(e.what());
    }
  } else {
    allow(lj, "load", {"A0", "frequency", "phase", "ramp", "plate_half_length", "gain", "lag"});
  }
  const double A0 = program ? 0.0 : num(lj, "load", "A0", 0, 0.0, 1e7, true);
  const double freq = program ? 0.0 : num(lj, "load", "frequency", 0, 1e-3, 1e3, true);
  const double phase = num(lj, "load", "phase", 0.0, -10.0, 10.0);
  const double ramp = num(lj, "load", "ramp", 0.0, 0.0, 100.0);
  const double plate = num(lj, "load", "plate_half_length", 0.1, 0.01, 0.5);
  // The actuator delivers `gain` times the commanded force (a pressure-to-force calibration off
  // by that factor: the diagnosis's load_calibration, docs/diagnosis.md).
  const double load_gain = num(lj, "load", "gain", 1.0, 0.1, 10.0);
  // The actuator delivers its command through a first-order lag of time constant `lag` seconds
  // (solver/loading/actuator.h: the diagnosis's actuator_dynamics). 0: without lag.
  const double load_lag = num(lj, "load", "lag", 0.0, 0.0, 1.0);

  const json& cj = doc["coupling"];
  allow(cj, "coupling",
        {"substeps", "steps", "integrator", "alpha", "rho_inf", "implicit_interface", "implicit_damping", "interface_solver",
         "refactor_tolerance", "stability_check", "modes"});
  for (const char* k : {"implicit_interface", "implicit_damping", "stability_check"})
    if (cj.contains(k) && !cj[k].is_boolean()) fail(std::string("coupling.") + k, "expected true or false");
  co.implicit_interface = cj.value("implicit_interface", true);
  co.implicit_damping = cj.value("implicit_damping", true);
  co.refactor_tolerance = num(cj, "coupling", "refactor_tolerance", co.refactor_tolerance, 0.0, 1.0);
  if (cj.contains("interface_solver")) {
    const json& v = cj["interface_solver"];
    if (!v.is_string() || (v != "direct" && v != "iterative"))
      fail("coupling.interface_solver", "expected \"direct\" or \"iterative\"");
    co.direct_interface = v == "direct";
  }
  // The MFBD body reduced to its lowest modes with a static correction (docs/mfbd.md "Modal
  // reduction"); it solves the interface directly, so it needs the implicit interface.
  co.modes = static_cast<int>(num(cj, "coupling", "modes", 0, 0, 2000));
  if (cj.contains("modes") && cj["modes"].get<double>() != co.modes) fail("coupling.modes", "expected a whole number of modes");
  if (co.modes > 0 && !co.implicit_interface) fail("coupling.modes", "a modal body needs the implicit interface (implicit_interface true)");
  if (co.modes > 0 && !co.direct_interface) fail("coupling.modes", "a modal body solves its interface directly (interface_solver \"direct\")");
  const bool stability_check = cj.value("stability_check", true);
  co.substeps = static_cast<int>(num(cj, "coupling", "substeps", 10, 1, 1000));
  // With a loading program the steps may be left out: the program's length (known once the
  // bed gives the DEM step).
  std::int64_t steps = static_cast<std::int64_t>(num(cj, "coupling", "steps", 0, 1, 1e9, !program));
  const std::string integ = cj.value("integrator", std::string("newmark"));
  if (integ == "newmark")
    co.integrator = mfbd::AlphaParameters::newmark_average_acceleration();
  else if (integ == "hht")
    co.integrator = mfbd::AlphaParameters::hht(num(cj, "coupling", "alpha", -0.05, -1.0 / 3, 0.0));
  else if (integ == "generalized-alpha")
    co.integrator = mfbd::AlphaParameters::from_rho_inf(num(cj, "coupling", "rho_inf", 0.9, 0.0, 1.0));
  else
    fail("coupling.integrator", "'" + integ + "' (accepted: newmark, hht, generalized-alpha)");
  std::int64_t every = 0;  // 0: a twentieth of the steps
  bool vtu = true;
  if (doc.contains("output")) {
    const json& oj = doc["output"];
    allow(oj, "output", {"every", "vtu"});
    every = static_cast<std::int64_t>(num(oj, "output", "every", 0.0, 1, 1e9));
    if (oj.contains("vtu")) {
      if (!oj["vtu"].is_boolean()) fail("output.vtu", "expected true or false");
      vtu = oj["vtu"].get<bool>();
    }
  }

  // A compliant, damped subgrade under the bed (the bench's gravel and clay over its rigid
  // floor): the bed's base plane rides on a mass, spring and dashpot from the first coupling
  // step, given per sleeper as the reduced track model takes them (docs/coupled-scene.md).
  std::optional<dem::PlaneSupport> subgrade;
  if (doc.contains("subgrade")) {
    const json& gj = doc["subgrade"];
    if (!gj.is_object()) fail("subgrade", "expected {stiffness (N/m), damping (N s/m), mass (kg)}, each per sleeper");
    allow(gj, "subgrade", {"stiffness", "damping", "mass"});
    subgrade = dem::PlaneSupport{num(gj, "subgrade", "mass", 620.0, 1.0, 1e7), num(gj, "subgrade", "stiffness", 0, 1e4, 1e12, true),
                                 num(gj, "subgrade", "damping", 0.0, 0.0, 1e9)};
  }

  // Rails over the bed's sleepers (docs/coupled-scene.md "Rails"): Euler–Bernoulli beams on the
  // rail pads at every sleeper's rail seats, free ends `overhang` beyond the outer sleepers; the
  // flexible sleepers carry them on their loading plates, the fixed ones hold their seats still.
  struct RailsSpec {
    mfbd::RailSection section;
    RailPad pad;
    double overhang = -1;     // m; < 0: half the bed's sleeper spacing
    double max_element = 0.1;  // m
  };
  std::optional<RailsSpec> rails_spec;
  if (doc.contains("rails")) {
    const json& rj = doc["rails"];
    if (!rj.is_object()) fail("rails", "expected {section, pad, overhang, max_element} (each optional: CHN60 on the rail pads of Zhai et al.)");
    allow(rj, "rails", {"section", "pad", "overhang", "max_element"});
    RailsSpec r;
    if (rj.contains("section")) {
      const json& x = rj["section"];
      allow(x, "rails.section", {"youngs_modulus", "inertia", "mass_per_m"});
      r.section.youngs_modulus = num(x, "rails.section", "youngs_modulus", r.section.youngs_modulus, 1e6, 1e13);
      r.section.inertia = num(x, "rails.section", "inertia", r.section.inertia, 1e-14, 1.0);
      r.section.mass_per_m = num(x, "rails.section", "mass_per_m", r.section.mass_per_m, 1e-3, 1e4);
    }
    if (rj.contains("pad")) {
      const json& x = rj["pad"];
      allow(x, "rails.pad", {"stiffness", "damping"});
      r.pad.stiffness = num(x, "rails.pad", "stiffness", r.pad.stiffness, 1.0, 1e12);
      r.pad.damping = num(x, "rails.pad", "damping", r.pad.damping, 0.0, 1e9);
    }
    r.overhang = num(rj, "rails", "overhang", -1.0, 0.0, 100.0);
    r.max_element = num(rj, "rails", "max_element", r.max_element, 1e-3, 10.0);
    rails_spec = r;
  }

  // Monitoring points of the scene's own under the flexible sleeper (a ballast displacement
  // transducer, or the study's points on a bed of another depth): each the stones around a point
  // `depth` below the sleeper's bottom, `along` it from its centre (default: the rail seat) and
  // `across` it (default 0), averaged within `radius`. Placed once the sleeper is.
  struct ScenePoint {
    std::string name;
    double depth = 0, radius = 0, across = 0;
    std::optional<double> along;
  };
  std::vector<ScenePoint> scene_points;
  if (doc.contains("points")) {
    const json& pa = doc["points"];
    if (!pa.is_array() || pa.empty()) fail("points", "expected a non-empty array of {name, depth (m), along, across, radius}");
    for (std::size_t k = 0; k < pa.size(); ++k) {
      const std::string at = "points[" + std::to_string(k) + "]";
      const json& pj = pa[k];
      if (!pj.is_object()) fail(at, "expected {name, depth (m), along, across, radius}");
      allow(pj, at, {"name", "depth", "along", "across", "radius"});
      ScenePoint sp;
      if (!pj.contains("name") || !pj["name"].is_string()) fail(at + ".name", "expected a name of letters, digits, '_' or '-'");
      sp.name = pj["name"].get<std::string>();
      if (sp.name.empty() || sp.name.size() > 32 ||
          !std::all_of(sp.name.begin(), sp.name.end(), [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-'; }))
        fail(at + ".name", "'" + sp.name + "': 1 to 32 letters, digits, '_' or '-' (it names series columns)");
      for (const auto& q : scene_points)
        if (q.name == sp.name) fail(at + ".name", "'" + sp.name + "' is named twice");
      sp.depth = num(pj, at, "depth", 0, 1e-4, 10.0, true);
      if (pj.contains("along")) sp.along = num(pj, at, "along", 0, -10.0, 10.0);
      sp.across = num(pj, at, "across", 0.0, -10.0, 10.0);
      sp.radius = num(pj, at, "radius", 0.0, 1e-4, 1.0);
      scene_points.push_back(sp);
    }
  }

  // The bed: a DEM scene, settled first; or a saved bed, already at rest.
  dem::BuiltScene bed;
  bed::Bed saved;
  bed::BedBuildOptions saved_options;  // what the saved bed was built with (its bed.json)
  int saved_sleeper = -1;
  std::int64_t settle_total = 0;
  double load_share = 1.0;  // of the actuator load on this model (half on a half-width bed)
  bool half = false;        // half a sleeper, cut at its centre (a half-width bed's symmetry plane)
  std::string bed_hash;
  double bed_dt = 0;        // the DEM step: the saved bed's, or the scene's
  std::vector<int> bed_numbers{4};  // the study's numbers of the bed's sleepers (a scene's one: 4)
  std::vector<int> flex_indices;    // saved bed: the flexible sleepers (0-based), the main one first
  std::vector<double> saved_masses;  // saved bed: its sleepers' masses
  std::vector<double> hanging_gaps;  // saved bed: each flexible sleeper's void below it (m), in the order of flex_indices
  if (from_saved) {
    allow(bj, "bed", {"saved", "sleeper", "sleepers", "bed_job", "gaps"});
    if (!bj["saved"].is_string()) fail("bed.saved", "expected the folder of a saved bed (bedtwin bed build --out)");
    fs::path dir = bj["saved"].get<std::string>();
    if (dir.is_relative() && !base_dir.empty()) dir = fs::path(base_dir) / dir;
    // bed.json says what the bed is (a check of the scene reads no more); the run loads it all.
    json meta;
    std::vector<double> masses;
    try {
      const std::string text = read_file((dir / "bed.json").string());
      bed_hash = probes::fnv1a_hex(text);
      meta = json::parse(text);
      saved_options = bed::bed_build_options_from_json(meta.at("options"), "bed.json options");
      for (const auto& sl : meta.at("sleepers")) masses.push_back(sl.at("mass_kg").get<double>());
      saved_masses = masses;
      sum.spheres = meta.at("report").at("spheres");
      sum.bodies = meta.at("report").at("stones");
      bed_dt = meta.at("report").at("time_step_s");
      if (!o.dry_run) saved = bed::load_bed(dir.string(), o.threads);
    } catch (const std::exception& e) {
      fail("bed.saved", "'" + dir.string() + "': " + e.what());
    }
    const int n = static_cast<int>(masses.size());
    if (n == 0) fail("bed.saved", "the bed has no sleepers");
    saved_sleeper = n / 2;
    if (bj.contains("sleeper")) {
      if (!bj["sleeper"].is_number_integer() || bj["sleeper"].get<int>() < 1 || bj["sleeper"].get<int>() > n)
        fail("bed.sleeper", "expected the number of one of the bed's " + std::to_string(n) + " sleepers (1 to " + std::to_string(n) + ")");
      saved_sleeper = bj["sleeper"].get<int>() - 1;
    }
    bed_numbers = probes::sleeper_numbers(bed::bed_preset(saved_options.preset));
    // Several flexible sleepers: the first listed is the main one (the series' and summary's
    // main columns are its); the others follow in their own columns.
    flex_indices = {saved_sleeper};
    if (bj.contains("sleepers")) {
      if (bj.contains("sleeper")) fail("bed.sleepers", "give bed.sleeper or bed.sleepers, not both");
      const json& l = bj["sleepers"];
      const std::string range = "the bed's " + std::to_string(n) + " sleepers (1 to " + std::to_string(n) + ")";
      if (!l.is_array() || l.empty()) fail("bed.sleepers", "expected a non-empty array of numbers of " + range);
      flex_indices.clear();
      for (std::size_t k = 0; k < l.size(); ++k) {
        const std::string at = "bed.sleepers[" + std::to_string(k) + "]";
        if (!l[k].is_number_integer() || l[k].get<int>() < 1 || l[k].get<int>() > n) fail(at, "expected the number of one of " + range);
        const int idx = l[k].get<int>() - 1;
        if (std::find(flex_indices.begin(), flex_indices.end(), idx) != flex_indices.end())
          fail(at, "sleeper " + std::to_string(idx + 1) + " (the study's " + std::to_string(bed_numbers.at(static_cast<std::size_t>(idx))) +
                       ") is listed twice");
        flex_indices.push_back(idx);
      }
      saved_sleeper = flex_indices.front();
    }
    // Hanging sleepers: each flexible sleeper (in the order of bed.sleepers, or the one of
    // bed.sleeper) placed `gaps[k]` m above where its rigid box stood, over a void; the rails
    // hold it there (docs/coupled-scene.md "A hanging sleeper").
    hanging_gaps.assign(flex_indices.size(), 0.0);
    if (bj.contains("gaps")) {
      const json& l = bj["gaps"];
      if (!l.is_array() || l.size() != flex_indices.size())
        fail("bed.gaps", "expected " + std::to_string(flex_indices.size()) + " gap" + (flex_indices.size() == 1 ? "" : "s") +
                             " (m), one per flexible sleeper in the order of " + (bj.contains("sleepers") ? "bed.sleepers" : "bed.sleeper"));
      for (std::size_t k = 0; k < l.size(); ++k) {
        const std::string at = "bed.gaps[" + std::to_string(k) + "]";
        if (!l[k].is_number() || !std::isfinite(l[k].get<double>()) || l[k].get<double>() < 0 || l[k].get<double>() > 0.05)
          fail(at, "expected a gap from 0 to 0.05 m");
        hanging_gaps[k] = l[k].get<double>();
      }
    }
    half = bed::bed_preset(saved_options.preset).half_width;
    load_share = half ? 0.5 : 1.0;
    // The rigid sleeper's box, its rail seats at the type III's share of the length.
    const auto& xs = saved_options.section;
    const double seat_share = g.rail_seat_x / g.length;
    g.length = xs.sleeper_length;
    g.rail_seat_x = seat_share * xs.sleeper_length;
    g.height_rail_seat = g.height_centre = xs.sleeper_height;
    g.bottom_width_rail_seat = g.bottom_width_centre = g.top_width_rail_seat = g.top_width_centre = xs.sleeper_width;
    if (half && g.nx % 2) fail("sleeper.mesh[0]", "must be even on a half-width bed (the sleeper is cut at its centre)");
    if (pad_model == "springs") {
      // The sprung pad's light layer nodes chattered against single stones on a packing where
      // its elements were much smaller than the stones (kSprungPadLeastElementD50). Said as the
      // scene is checked, so a check or a submission sees it too.
      const double d50 = bed::size_passing(saved_options.curve, 0.5);
      const double along = g.length / g.nx, across = g.bottom_width_centre / g.ny, size = std::sqrt(along * across);
      if (size < kSprungPadLeastElementD50 * d50) {
        std::ostringstream os;
        os.precision(3);
        os << "the sprung pad's elements (" << 1e3 * along << " × " << 1e3 * across << " mm, sleeper.mesh) are smaller than "
           << kSprungPadLeastElementD50 << " of the bed's median stone size (" << 1e3 * d50
           << " mm): pads this fine were measured to chatter against single stones (works 9–25 % apart; docs/paper.md "
              "\"The pad's mesh\"; measured on near-square elements); use fewer elements along or across the base "
              "(sleeper.mesh[0], [1])";
        sum.setup_warnings.push_back(os.str());
        if (o.on_warning) o.on_warning(os.str());
      }
    }
    // Its mass: the bed's sleeper's (the box's density set so), unless the density is given.
    if (!density_given)
      concrete.density = masses[static_cast<std::size_t>(saved_sleeper)] /
                         (xs.sleeper_length * (half ? 0.5 : 1.0) * xs.sleeper_width * xs.sleeper_height);
  } else {
    try {
      bed = dem::build_scene(doc["bed"], base_dir);
    } catch (const dem::SceneError& e) {
      throw CoupledSceneError(std::string("bed.") + e.what());
    }
    settle_total = bed.info.steps;
    bed_dt = bed.system->settings().dt;
  }
  if (rails_spec && !from_saved)
    fail("rails", "rails run over a saved bed's sleepers (bed.saved or bed.bed_job); a DEM scene's bed has one sleeper");
  if (std::any_of(hanging_gaps.begin(), hanging_gaps.end(), [](double x) { return x > 0; }) && !rails_spec)
    fail("bed.gaps", "a hanging sleeper hangs from the rails: give `rails` too (without them it would only drop onto the bed)");
  if (rails_spec && saved_masses.size() < 2)
    fail("rails", "the bed has one sleeper; rails run between two or more (on a periodic slice every sleeper moves alike)");
  // A loading program drives the sleeper through its actuator (F3–F5 on sleepers 3–5).
  int actuator = -1;
  if (program) {
    const int number = bed_numbers.at(static_cast<std::size_t>(std::max(0, saved_sleeper)));
    if (number < 3 || number > 5)
      fail(bj.is_object() && bj.contains("sleepers") ? "bed.sleepers[0]" : "bed.sleeper",
           "the flexible sleeper is the study's sleeper " + std::to_string(number) +
                              ", which no actuator drives (F3, F4, F5 act on sleepers 3, 4, 5)");
    actuator = number - 3;
    for (std::size_t i = 0; i < program->stages.size(); ++i)
      if (program->stages[i].type != "rest" && !program->stages[i].active[static_cast<std::size_t>(actuator)])
        fail("loading.stages[" + std::to_string(i) + "].actuators",
             "does not drive F" + std::to_string(number) + ", the actuator of the flexible sleeper " + std::to_string(number));
    if (steps == 0) {
      const double n = program->duration() / (bed_dt * co.substeps);
      if (!(n <= 1e9))
        fail("loading", "the program lasts " + std::to_string(program->duration()) + " s: " + std::to_string(n) +
                            " coupling steps, beyond the 1e9 a run may take");
      steps = std::max<std::int64_t>(1, std::llround(n));
    }
  }
  if (every == 0) every = std::max<std::int64_t>(1, steps / 20);
  const std::string dem_material_name = sj.contains("dem_material") ? sj["dem_material"].get<std::string>() : std::string("sleeper");
  if (o.dry_run && from_saved) {  // the bed's materials from its options; plates and stability when it runs
    if (bed::bed_materials(saved_options).find(dem_material_name) < 0)
      fail("sleeper.dem_material", "no bed material '" + dem_material_name + "'");
    sum.coupling_steps = steps;
    sum.substeps = co.substeps;
    sum.load_share = load_share;
    return sum;
  }
  dem::DemSystem& sys = from_saved ? *saved.sys : *bed.system;
  sum.spheres = sys.sphere_count();
  sum.bodies = sys.body_count();
  sum.settle_steps = settle_total;
  sum.coupling_steps = steps;
  sum.substeps = co.substeps;
  sum.saved_bed = from_saved ? bj["saved"].get<std::string>() : std::string();
  sum.saved_bed_hash = bed_hash;
  sum.load_share = load_share;
  const int dem_material = sys.materials().find(dem_material_name);
  if (dem_material < 0) fail("sleeper.dem_material", "no bed material '" + dem_material_name + "'");
  co.dem_material = dem_material;
  co.gravity = sys.settings().gravity;
  if (o.dry_run) return sum;
  const fs::path out = o.out_dir.empty() ? fs::path("out") : fs::path(o.out_dir);
  fs::create_directories(out);
  auto t0 = Clock::now();
  if (o.threads > 0) sys.set_threads(o.threads);
  // A saved state continues the phase it was saved in: the bed's settling, or the coupled steps.
  const json identity = from_saved ? json{{"scene", doc}, {"bed", bed_hash}} : doc;
  // Format 2: the loop state carries contact counts, peaks and the monitoring points.
  dem::ResumeJournal journal(o.resume_dir, "bedtwin-coupled-resume-2", identity, "scene");
  const json resumed = journal.load();
  const bool resume_coupled = !resumed.is_null() && resumed.at("stage") == "coupled";
  std::int64_t settled = 0;
  if (!resumed.is_null() && !resume_coupled) {
    sys.read_checkpoint(journal.checkpoint(resumed));
    settled = resumed.at("step");
  }
  for (std::int64_t k = resume_coupled ? settle_total : settled; k < settle_total; ++k) {
    try {
      sys.step();
    } catch (const std::invalid_argument& e) {  // the first step checks the time step
      throw CoupledSceneError(std::string("bed.dt: ") + e.what());
    }
    if (o.on_progress) o.on_progress(k + 1, settle_total, sys.time(), "settle");
    if (o.should_stop && o.should_stop() && k + 1 < settle_total) {
      journal.save({{"stage", "settle"}, {"step", k + 1}, {"detail", "settling the bed, step " + std::to_string(k + 1)}, {"simulated_s", sys.time()}}, sys);
      throw CoupledRunStopped("stopped while settling the bed (step " + std::to_string(k + 1) + ")");
    }
  }
  sum.wall_settle = std::chrono::duration<double>(Clock::now() - t0).count();
  sum.settle_steps = settle_total;

  // The sleeper on top of the bed, `gap` above the highest stone under its footprint (so it
  // starts clear of every stone; on a bed not quite at rest it may drop a little first).
  double top = -1e300, fastest = 0.0;
  if (resume_coupled) {  // where the settled bed put it, not where the stones are now
    top = resumed.at("placement").at("top");
    fastest = resumed.at("placement").at("fastest");
  }
  std::vector<double> box_overlap;  // saved bed: each sphere's overlap with the rigid box it stood against
  if (from_saved) {  // where the rigid sleeper's bottom was (a pad's bottom goes there)
    const auto& rs = saved.sleepers[static_cast<std::size_t>(saved_sleeper)];
    top = 1e300;
    for (const auto& v : sys.mesh(rs.mesh).vertices) top = std::min(top, v.z());
    cx = rs.x_centre;
    if (!resume_coupled) box_overlap = mesh_overlaps(sys, rs.mesh, top);
    sys.retire_mesh(rs.mesh);
  }
  // The other flexible sleepers of a saved bed, each where its rigid sleeper stood, driven by
  // its own actuator (none for a sleeper F3–F5 do not act on).
  struct OtherSleeper {
    int index = 0, number = 0, actuator = -1;  // in the bed (0-based), the study's number, F3–F5 as 0–2 or none
    double cx = 0, top = 0;
    std::vector<double> box_overlap;
    std::string tag;  // "sleeper<number>": its columns and files
    std::unique_ptr<CoupledBody> body;
    std::unique_ptr<loading::FirstOrderLag> hydraulics;
    std::unique_ptr<dem::PvdCollection> pvd;
    double settlement = 0, peak = 0, peak_after = 0, contacts_max = 0, contacts_sum = 0, reaction_sum = 0, load_sum = 0;
    double exchanged_dem = 0, exchanged_fe = 0, last_work_dem = 0, last_work_fe = 0;
  };
  std::vector<OtherSleeper> others(flex_indices.empty() ? 0 : flex_indices.size() - 1);
  for (std::size_t k = 0; k < others.size(); ++k) {
    OtherSleeper& os = others[k];
    os.index = flex_indices[k + 1];
    os.number = bed_numbers.at(static_cast<std::size_t>(os.index));
    os.actuator = os.number >= 3 && os.number <= 5 ? os.number - 3 : -1;
    os.tag = "sleeper" + std::to_string(os.number);
    const auto& rs = saved.sleepers[static_cast<std::size_t>(os.index)];
    os.top = 1e300;
    for (const auto& v : sys.mesh(rs.mesh).vertices) os.top = std::min(os.top, v.z());
    os.cx = rs.x_centre;
    if (!resume_coupled) os.box_overlap = mesh_overlaps(sys, rs.mesh, os.top);
    sys.retire_mesh(rs.mesh);
  }
  for (int s = 0; s < sys.sphere_count() && !resume_coupled && !from_saved; ++s) {
    const dem::Vec3& x = sys.sphere_position(s);
    if (std::abs(x.x() - cx) > 0.5 * g.length) continue;
    // Under the sleeper's bottom outline at this x (its width varies along the length).
    const double w = 0.5 * mfbd::sleeper_section(g, x.x() - cx).bottom_width + sys.sphere_radius(s);
    if (std::abs(x.y() - cy) > w) continue;
    top = std::max(top, x.z() + sys.sphere_radius(s));
    fastest = std::max(fastest, sys.sphere_velocity(s).norm());
  }
  if (top < -1e299) fail("sleeper.centre", "no particles under the sleeper's footprint");
  sum.bed_fastest_speed = fastest;  // reported: a bed not at rest makes the start a drop
  sum.placed_at = from_saved ? top : top + gap;
  const bool with_pad = pad_model == "hex8" || pad_model == "springs";
  if (with_pad) g.pad_thickness = pad.thickness;
  mfbd::HexMesh mesh = mfbd::sleeper_mesh(g);
  if (half) mesh = mfbd::keep_elements(mesh, [](const mfbd::Vec3& x) { return x.x() >= -1e-12; });
  // `springs`: the pad a layer of its own joined to the sleeper by springs (the study's joint).
  const int sleeper_nodes = static_cast<int>(mesh.nodes.size());  // the sleeper's and a bonded pad's
  std::optional<mfbd::SprungPad> sprung;
  if (pad_model == "springs") sprung = mfbd::split_pad(mesh, g, pad);
  std::vector<int> bottom_nodes, top_centre;  // bottom: the sleeper's (over a sprung pad, not the pad's copies)
  for (int i = 0; i < sleeper_nodes; ++i)
    if (std::abs(mesh.nodes[i].z()) < 1e-12) bottom_nodes.push_back(i);
  int acc_node = 0;
  double best = 1e300;
  for (int i = 0; i < static_cast<int>(mesh.nodes.size()); ++i) {
    const double d = (mesh.nodes[i] - mfbd::Vec3(0, 0, g.height_centre)).norm();
    if (d < best) {
      best = d;
      acc_node = i;
    }
  }
  std::vector<mfbd::Elastic> mats = {concrete};
  if (pad_model == "hex8") mats.push_back(mfbd::calibrate_pad(g, pad).material);
  if (sprung) mats.push_back(sprung->layer);
  const double z_shift = (from_saved ? top + hanging_gaps.front() : top + gap) + (with_pad ? pad.thickness : 0.0);
  // The sleeper's own frame (x along it, z up from its bottom) to the bed's: shifted, and on a
  // saved bed turned a quarter about z (its length across the track, along y).
  const std::vector<mfbd::Vec3> local = mesh.nodes;
  for (auto& x : mesh.nodes)
    x = from_saved ? mfbd::Vec3(cx - x.y(), x.x(), x.z() + z_shift) : mfbd::Vec3(x.x() + cx, x.y() + cy, x.z() + z_shift);
  const int n = 3 * static_cast<int>(mesh.nodes.size());
  std::vector<char> fixed(n, 0);
  if (guided)
    for (int i = 0; i < n; i += 3) fixed[i] = fixed[i + 1] = 1;  // the study: sleepers move vertically only
  if (half)  // the symmetry plane at the sleeper's centre: no motion across it
    for (int i = 0; i < n / 3; ++i)
      if (std::abs(local[static_cast<std::size_t>(i)].x()) < 1e-12) fixed[3 * i + (from_saved ? 1 : 0)] = 1;
  if (co.modes > 0) {
    const auto free_dofs = std::count(fixed.begin(), fixed.end(), 0);
    if (co.modes > free_dofs)
      fail("coupling.modes", std::to_string(co.modes) + " modes, but the sleeper has " + std::to_string(free_dofs) + " free degrees of freedom");
  }
  // The DEM sees the faces that do not face up, but not the sleeper's bottom above a sprung pad.
  // A flexible sleeper with its bottom at zs: the pad's joints and its own damping added.
  const bool hide_bottom = sprung.has_value();
  // A modal body's modes left out keep the stiffness-proportional damping: the sleeper's
  // Rayleigh β and, under a stone, the pad's own (docs/mfbd.md "Modal reduction").
  co.modal_residual_tau = co.rayleigh_beta + (with_pad && pad_loss > 0 ? pad_loss / (2 * M_PI * pad_loss_hz) : 0.0);
  const auto make_body = [&](const mfbd::HexMesh& m, const std::vector<mfbd::Elastic>& ms, double zs) {
    auto b = std::make_unique<CoupledBody>(
        sys, m, ms, fixed,
        [hide_bottom, zs](const mfbd::Vec3& x, const mfbd::Vec3& nrm) {
          return nrm.z() < 0.5 && !(hide_bottom && nrm.z() < -0.5 && std::abs(x.z() - zs) < 1e-9);
        },
        co);
    if (sprung) mfbd::add_pad_joints(b->stiffness(), *sprung);
    if (with_pad && pad_loss > 0)
      b->damping() = (pad_loss / (2 * M_PI * pad_loss_hz)) * mfbd::pad_stiffness_matrix(m, ms[1], sprung ? &*sprung : nullptr);
    return b;
  };
  const std::unique_ptr<CoupledBody> main_body = make_body(mesh, mats, z_shift);
  CoupledBody& body = *main_body;
  // Loading plates: the top nodes within plate_half_length of each rail seat share the load
  // (half a sleeper has the one at +rail_seat_x); each rail seat carries half the actuator load.
  std::vector<int> plate_nodes[2];
  for (int i = 0; i < static_cast<int>(mesh.nodes.size()); ++i) {
    const mfbd::Vec3& x = local[static_cast<std::size_t>(i)];
    const double h = mfbd::sleeper_section(g, x.x()).height;
    if (std::abs(x.z() - h) > 1e-9) continue;
    for (int s = 0; s < 2; ++s)
      if (std::abs(x.x() - (s == 0 ? -g.rail_seat_x : g.rail_seat_x)) <= plate && (!half || x.x() > 0)) plate_nodes[s].push_back(i);
  }
  if ((!half && plate_nodes[0].empty()) || plate_nodes[1].empty())
    fail("load.plate_half_length", "no top nodes under the loading plates; refine the mesh");
  // The program's forces. A run of the program's length ends within half an MFBD step of its end
  // (the steps are its length rounded): there the program's last force holds, rather than zero;
  // a run given more steps than the program has nothing on the actuators after that.
  const double program_hold = 0.5 * bed_dt * co.substeps;
  const auto program_force = [&](double t) {
    const double end = program->duration();
    return program->force(t >= end && t < end + program_hold ? std::nextafter(end, 0.0) : t);
  };
  auto command_at = [&](double t) {
    if (program) return program_force(t)[static_cast<std::size_t>(actuator)];
    const double r = ramp > 0 ? std::min(1.0, t / ramp) : 1.0;
    return r * 0.5 * A0 * (std::sin(2 * M_PI * freq * t + phase) + 1.0);
  };
  // The hydraulics: the force the actuator's oil pressure stands for, the command through the
  // actuator's lag on the grid of MFBD steps; the calibration gain scales what reaches the sleeper.
  loading::FirstOrderLag hydraulics(command_at, load_lag, sys.settings().dt * co.substeps);
  auto load_at = [&](double t) { return load_gain * hydraulics(t); };
  const auto plate_force = [&](double total) {  // on the plates' top nodes, half on each rail seat
    Vec F = Vec::Zero(n);
    for (const auto& pn : plate_nodes)
      for (int i : pn) F(3 * i + 2) -= 0.5 * total / static_cast<double>(pn.size());
    return F;
  };
  // The rails (built once every sleeper is): their pads' far ends join each flexible sleeper's load.
  std::unique_ptr<TrackRails> rails;
  body.set_load([&](double t) {
    Vec F = plate_force(load_at(t));
    if (rails) rails->add_sleeper_load(0, t, F);
    return F;
  });
  // The other flexible sleepers: the same mesh, pad, damping and supports, each with its rigid
  // sleeper's mass; with a loading program each carries its own actuator's force (none where no
  // actuator acts), with a load of the scene's own the same load as the main one.
  std::vector<CoupledBody*> all{&body};
  for (auto& os : others) {
    mfbd::HexMesh m = mesh;
    const double zs = os.top + hanging_gaps[static_cast<std::size_t>(&os - others.data()) + 1] + (with_pad ? pad.thickness : 0.0);
    for (std::size_t i = 0; i < m.nodes.size(); ++i) m.nodes[i] = mfbd::Vec3(os.cx - local[i].y(), local[i].x(), local[i].z() + zs);
    std::vector<mfbd::Elastic> om = mats;
    if (!density_given) {
      const auto& xs = saved_options.section;
      om[0].density = saved_masses[static_cast<std::size_t>(os.index)] /
                      (xs.sleeper_length * (half ? 0.5 : 1.0) * xs.sleeper_width * xs.sleeper_height);
    }
    os.body = make_body(m, om, zs);
    const int a = os.actuator;
    os.hydraulics = std::make_unique<loading::FirstOrderLag>(
        [&, a](double t) { return program ? (a >= 0 ? program_force(t)[static_cast<std::size_t>(a)] : 0.0) : command_at(t); },
        load_lag, sys.settings().dt * co.substeps);
    loading::FirstOrderLag* hyd = os.hydraulics.get();
    const int which = static_cast<int>(all.size());
    os.body->set_load([&, hyd, which](double t) {
      Vec F = plate_force(load_gain * (*hyd)(t));
      if (rails) rails->add_sleeper_load(which, t, F);
      return F;
    });
    all.push_back(os.body.get());
  }
  std::vector<int> bed_to_flexible;  // saved bed: each bed sleeper's index in `all`, or −1 (a fixed rigid one)
  if (rails_spec) {
    const int nb = static_cast<int>(saved.sleepers.size());
    bed_to_flexible.assign(static_cast<std::size_t>(nb), -1);
    for (std::size_t k = 0; k < flex_indices.size(); ++k) bed_to_flexible[static_cast<std::size_t>(flex_indices[k])] = static_cast<int>(k);
    double xlo = 1e300, xhi = -1e300;
    for (const auto& rs : saved.sleepers) xlo = std::min(xlo, rs.x_centre), xhi = std::max(xhi, rs.x_centre);
    const double spacing = (xhi - xlo) / std::max(1, nb - 1);
    const double overhang = rails_spec->overhang >= 0 ? rails_spec->overhang : 0.5 * spacing;
    // The seats: the plates' top nodes, weighted as the actuator's load spreads over them; on a
    // half-width bed the one rail over the half sleeper's seat.
    std::vector<RailSeat> seats;
    for (int j = 0; j < nb; ++j)
      for (int s = half ? 1 : 0; s < 2; ++s) {
        RailSeat seat{half ? 0 : s, saved.sleepers[static_cast<std::size_t>(j)].x_centre - xlo + overhang, bed_to_flexible[static_cast<std::size_t>(j)], {}};
        if (seat.sleeper >= 0)
          for (int i : plate_nodes[s]) seat.weights.push_back({3 * i + 2, 1.0 / static_cast<double>(plate_nodes[s].size())});
        seats.push_back(std::move(seat));
      }
    try {
      rails = std::make_unique<TrackRails>(rails_spec->section, rails_spec->pad, half ? 1 : 2, xhi - xlo + 2 * overhang, rails_spec->max_element,
                                           std::move(seats), sys.settings().dt * co.substeps, co.integrator, -sys.settings().gravity.z());
    } catch (const std::invalid_argument& e) {
      const std::string why = e.what();
      fail("rails", why.rfind("rails: ", 0) == 0 ? why.substr(7) : why);
    }
    // The pad between the rail and the lighter of what it joins (a bay of rail, a sleeper's
    // share at one seat) is integrated one step apart: refused beyond ω Δt = 0.5, where the
    // neighbour sleeper's seat was 3.8 % off the track solved as one (tests/coupling/test_rails.cpp).
    double seat_mass = 1e300;  // the lightest flexible sleeper's share at one seat
    for (const CoupledBody* b : all) seat_mass = std::min(seat_mass, b->mass() / (half ? 1.0 : 2.0));
    const double bay = rails_spec->section.mass_per_m * spacing;
    const double w = std::sqrt(rails_spec->pad.stiffness / std::min(bay, seat_mass)), wdt = w * rails->dt();
    if (wdt > 0.5)
      fail("rails.pad.stiffness", "the rail pad of " + fmt_g(rails_spec->pad.stiffness) + " N/m on " + fmt_g(std::min(bay, seat_mass)) +
                                      " kg has ω Δt = " + fmt_g(wdt) + " at this MFBD step (at most 0.5): a softer pad or fewer DEM steps per MFBD step");
    // (CoupledBody forms its Rayleigh β K from the stiffness with the seats in it: taken off here.)
    for (std::size_t k = 0; k < all.size(); ++k)
      rails->add_seat_terms(static_cast<int>(k), all[k]->stiffness(), all[k]->damping(), co.rayleigh_beta);
    sum.rails = {{"rails", rails->rails()}, {"length_m", xhi - xlo + 2 * overhang}, {"overhang_m", overhang}, {"elements", rails->elements()},
                 {"mass_kg", rails->mass()}, {"pad_omega_dt", wdt},
                 {"section", {{"youngs_modulus_Pa", rails_spec->section.youngs_modulus}, {"inertia_m4", rails_spec->section.inertia},
                              {"mass_per_m_kg", rails_spec->section.mass_per_m}}},
                 {"pad", {{"stiffness_N_per_m", rails_spec->pad.stiffness}, {"damping_Ns_per_m", rails_spec->pad.damping}}},
                 {"seats_on", json::array()}};
    for (int j = 0; j < nb; ++j)
      sum.rails["seats_on"].push_back({{"sleeper", bed_numbers.at(static_cast<std::size_t>(j))}, {"flexible", bed_to_flexible[static_cast<std::size_t>(j)] >= 0}});
  }

  // On a saved bed the sleeper (and a pad under it) takes the rigid sleeper's place. A pad raises
  // the sleeper by its thickness, into stones beside the rigid sleeper's top (crib stones, the
  // shoulder at its end). Stones with their centre above the rigid sleeper's bottom that the new
  // surface overlaps by more than 2 % of a sphere's radius beyond their overlap with the rigid
  // box, or whose centre lies inside the new sleeper, are taken out of the bed: frozen and set
  // aside above it, where they touch nothing; the summary counts them. The stones under the
  // sleeper are never moved.
  if (from_saved && resume_coupled) sum.stones_set_aside = resumed.at("placement").value("set_aside", 0);
  if (from_saved && !resume_coupled) {
    std::vector<int> aside;
    const auto take_out = [&](const CoupledBody& b, double top_b, const std::vector<double>& box_ov) {
      for (int b2 : bodies_in_the_way(sys, b.dem_mesh(), top_b, box_ov))  // a stone two new sleepers overlap is taken out once
        if (std::find(aside.begin(), aside.end(), b2) == aside.end()) aside.push_back(b2);
    };
    take_out(body, top, box_overlap);
    for (const auto& os : others) take_out(*os.body, os.top, os.box_overlap);
    set_aside(sys, aside);
    sum.stones_set_aside = static_cast<int>(aside.size());
  }

  // Stability of the staggered exchange. The DEM forces reach the body one MFBD step late. With
  // the explicit interface a light surface node on stiff contacts is then an explicit
  // oscillator: stable only while Δt_MFBD < 2/ω_c, ω_c = √(k_c / m_node). k_c: the tangent Hertz
  // stiffness k₁ = 2E*√(Rδ) at an overlap δ of 1 % of the smallest radius, for the bed material
  // against the sleeper's, taken four times (contacts per node); m_node: the lightest surface
  // node (row sum of M); refused beyond half that step. With the implicit interface the
  // contacts' tangent is in the MFBD step, so that oscillator is integrated implicitly; what the
  // body still sees one step late is the stones' own answer on those contacts: per free stone
  // ω_s = √(k₁/m_stone) on one contact of each of its spheres (δ 1 % of that sphere's radius),
  // the largest over the bed, refused beyond ω_s Δt = 0.5 (on the example bed with the study's
  // mesh the exchange error grew with the step to 9.3 % at 10 DEM steps per MFBD step and 22.7 %
  // at 20, where a run warns from 10 %; docs/mfbd.md). There the larger of the two limits
  // applies (the node's was measured sound without a pad); the bonded hex8 pad keeps the node's
  // (its bottom nodes sit between a soft layer and stiff contacts: it chattered at 2 and blew up
  // at 4 where the node's estimate allowed 3).
  {
    const double dt = sys.settings().dt;
    double rmin = 1e300;
    int bed_material = 0;
    for (int s = 0; s < sys.sphere_count(); ++s)
      if (sys.sphere_radius(s) < rmin) {
        rmin = sys.sphere_radius(s);
        bed_material = sys.sphere_material(s);
      }
    const auto contact_stiffness = [&](int material, double r) {
      return 2.0 * sys.materials().law(material, dem_material).e_star * std::sqrt(r * 0.01 * r);
    };
    const double kc = 4.0 * contact_stiffness(bed_material, rmin);
    const mfbd::Assembled am = mfbd::assemble(mesh, mats);
    double mmin = 1e300;
    for (int node : body.surface().nodes) {
      double row = 0;
      for (mfbd::SpMat::InnerIterator it(am.M, 3 * node + 2); it; ++it) row += it.value();
      mmin = std::min(mmin, row);
    }
    const double node_dt = 2.0 / std::sqrt(kc / mmin);
    const int node_most = std::max(0, static_cast<int>(std::floor(0.5 * node_dt / dt)));
    double w2 = 0, stone_mass = 0, stone_k = 0;  // the stiffest stone for its mass
    for (int s = 0; s < sys.sphere_count(); ++s) {
      const int b = sys.sphere_body(s);
      if (sys.body_frozen(b)) continue;
      const double k = contact_stiffness(sys.sphere_material(s), sys.sphere_radius(s));
      if (k / sys.body_mass(b) > w2) w2 = k / sys.body_mass(b), stone_mass = sys.body_mass(b), stone_k = k;
    }
    // A modal body takes the same limits (its run at the stones' limit on the example was
    // measured; the bonded pad's node limit is kept for it too, unmeasured there).
    const bool implicit_limit = co.implicit_interface && pad_model != "hex8";
    const int stone_most = w2 > 0 ? std::max(0, static_cast<int>(std::floor(0.5 / (std::sqrt(w2) * dt)))) : 0;
    const bool by_stones = implicit_limit && w2 > 0 && stone_most > node_most;
    sum.stability_limited_by = by_stones ? "stone" : "surface node";
    sum.critical_fe_dt = by_stones ? 2.0 / std::sqrt(w2) : node_dt;
    sum.max_stable_substeps = by_stones ? stone_most : node_most;
    if (stability_check && co.substeps > sum.max_stable_substeps)
      fail("coupling.substeps",
           std::to_string(co.substeps) + " DEM steps per MFBD step is beyond the stable range for this bed and sleeper (at most " +
               std::to_string(sum.max_stable_substeps) + ": " +
               (by_stones ? "the stones' answer, a stone of " + fmt_g(stone_mass) + " kg on a contact of ~" + fmt_g(stone_k) + " N/m"
                          : "the lightest surface node, " + fmt_g(mmin) + " kg, on contacts of ~" + fmt_g(kc) + " N/m" +
                                (implicit_limit && w2 == 0 ? "; no free stone gives the implicit interface's limit" : "")) +
               ")");
  }
  sum.spheres = sys.sphere_count();
  sum.bodies = sys.body_count();
  sum.fe_nodes = static_cast<int>(mesh.nodes.size());
  sum.fe_elements = static_cast<int>(mesh.elements.size());
  sum.coupling_steps = steps;
  sum.substeps = co.substeps;
  sum.dem_dt = sys.settings().dt;
  sum.fe_dt = sys.settings().dt * co.substeps;
  sum.sleeper_mass = body.mass();
  // The monitoring points of a saved bed (the study's, under its sleepers; docs/bed.md), their
  // stones chosen on the bed as it stands before the run (a resumed run chooses the same).
  std::optional<probes::PointTracker> tracker;
  std::vector<double> point_z0, point_vz, point_amax, point_dmax, pz, pvz;
  if (from_saved || !scene_points.empty()) {
    std::vector<probes::MonitoringPoint> points;
    double radius = 0.06;  // the study's 60 mm under a 350 mm layer, in proportion on another bed
    if (from_saved) {
      points = probes::study_points(saved);
      radius = probes::point_radius(saved.options.section);
    } else {
      double base_z = 1e300;
      for (const auto& pl : sys.planes())
        if (pl.normal.z() > 0.99) base_z = std::min(base_z, pl.point.z());
      if (base_z < sum.placed_at) radius = 0.06 * (sum.placed_at - base_z) / 0.35;
    }
    for (std::size_t k = 0; k < scene_points.size(); ++k) {
      const ScenePoint& sp = scene_points[k];
      const std::string at = "points[" + std::to_string(k) + "]";
      for (const auto& q : points)
        if (q.name == sp.name) fail(at + ".name", "'" + sp.name + "' is one of the saved bed's monitoring points; name it otherwise");
      if (half && sp.along.value_or(g.rail_seat_x) < 0)
        fail(at + ".along", "this half-width bed holds the sleeper's half at along >= 0 only");
      probes::MonitoringPoint mp;
      mp.name = sp.name;
      mp.sleeper = bed_numbers.at(static_cast<std::size_t>(std::max(0, saved_sleeper)));
      mp.depth = sp.depth;
      mp.radius = sp.radius;
      const double along = sp.along.value_or(g.rail_seat_x);
      // The sleeper's frame to the bed's, as its nodes are placed.
      mp.position = from_saved ? dem::Vec3(cx - sp.across, along, sum.placed_at - sp.depth)
                               : dem::Vec3(along + cx, sp.across + cy, sum.placed_at - sp.depth);
      points.push_back(mp);
    }
    tracker.emplace(sys, points, radius);
    tracker->state(sys, point_z0, point_vz);
    point_amax.assign(point_z0.size(), 0.0);
    point_dmax.assign(point_z0.size(), 0.0);
  }
  sum.columns = coupled_series_columns();
  for (std::size_t p = 0; tracker && p < tracker->points().size(); ++p) {
    sum.columns.push_back({"point" + tracker->points()[p].name + "_displacement", "m"});
    sum.columns.push_back({"point" + tracker->points()[p].name + "_acceleration", "m/s^2"});
  }
  // The subgrade: the base is the lowest plane facing up; it carries the whole bed, so it takes
  // the subgrade of every sleeper on it (half of one on a half-width bed). Engaged under the
  // settled bed's load here; a resumed run has it, and its motion, from its checkpoint.
  int base_plane = -1;
  double base_down_max = 0;  // the base's largest downward displacement over the samples
  if (subgrade) {
    for (int w = 0; w < static_cast<int>(sys.planes().size()); ++w) {
      const auto& pl = sys.planes()[static_cast<std::size_t>(w)];
      if (pl.normal.z() > 0.99 && (base_plane < 0 || pl.point.z() < sys.planes()[static_cast<std::size_t>(base_plane)].point.z()))
        base_plane = w;
    }
    if (base_plane < 0) fail("subgrade", "the bed has no base plane (a plane wall facing up) to stand on a subgrade");
    const double share = static_cast<double>(bed_numbers.size()) * load_share;
    const dem::PlaneSupport floor{share * subgrade->mass, share * subgrade->stiffness, share * subgrade->damping};
    if (!resume_coupled) {
      for (const auto& c : sys.contacts())
        if (c.j == -(base_plane + 1) && sys.body_frozen(sys.sphere_body(c.i)))
          fail("subgrade", "a frozen stone stands on the base (body " + std::to_string(sys.sphere_body(c.i)) +
                               "): it would not follow a moving floor");
      sys.support_plane(base_plane, floor);
    }
    sum.subgrade = {{"per_sleeper", {{"stiffness_N_per_m", subgrade->stiffness}, {"damping_Ns_per_m", subgrade->damping}, {"mass_kg", subgrade->mass}}},
                    {"sleepers_on_base", share},
                    {"base", {{"stiffness_N_per_m", floor.stiffness}, {"damping_Ns_per_m", floor.damping}, {"mass_kg", floor.mass}}}};
    sum.columns.push_back({"base_displacement", "m"});
  }
  // With a lag, the force the oil pressure stands for (the whole actuator's, before the gain and
  // the load share) is its own column: a bench log reads P4 from it (analysis/synth.cpp).
  if (load_lag > 0) sum.columns.push_back({"actuator_hydraulic", "N"});
  // The other flexible sleepers' own columns, after the main one's.
  for (const auto& os : others)
    for (const auto& [name, unit] : {std::pair<const char*, const char*>{"settlement", "m"}, {"acceleration", "m/s^2"}, {"load", "N"},
                                     {"reaction", "N"}, {"contacts", "1"}})
      sum.columns.push_back({os.tag + "_" + name, unit});
  // The rails: their deflection over the main sleeper's seats (mean, down positive) and each
  // flexible sleeper's pad force from them (down positive).
  if (rails) {
    sum.columns.push_back({"rail_deflection", "m"});
    sum.columns.push_back({"rail_seat_force", "N"});
    for (const auto& os : others) sum.columns.push_back({os.tag + "_rail_seat_force", "N"});
  }
  const double fe_dt = sys.settings().dt * co.substeps;
  // Peaks from 0.5 s on, as the study reports accelerations; over the whole of a shorter run.
  const double peaks_after = static_cast<double>(steps) * fe_dt > 0.5 ? 0.5 : 0.0;
  double contacts_max = 0, contacts_sum = 0, peak_after = 0, last_t = 0;
  // The work exchanged at the interface in both directions (the cumulative works' total
  // variation over the samples): the scale a net mismatch is judged against.
  double exchanged_dem = 0, exchanged_fe = 0, last_work_dem = 0, last_work_fe = 0;
  double force_peak_load = -1e300;  // the load at which forces_at_peak was taken

  // Rows go out as they are sampled, so a run stopped early keeps what it computed; a resumed
  // run cuts the file back to the rows of its saved state and goes on.
  const fs::path csv_path = out / "series.csv";
  dem::PvdCollection pvd_p((out / "particles.pvd").string()), pvd_s((out / "sleeper.pvd").string());
  for (auto& os : others) os.pvd = std::make_unique<dem::PvdCollection>((out / (os.tag + ".pvd")).string());
  // The state of the other sleepers' statistics (a resume point keeps it).
  const auto other_loop = [](const OtherSleeper& os) {
    return json{{"settlement", os.settlement}, {"peak", os.peak}, {"peak_after", os.peak_after}, {"contacts_max", os.contacts_max},
                {"contacts_sum", os.contacts_sum}, {"reaction_sum", os.reaction_sum}, {"load_sum", os.load_sum},
                {"exchanged_dem", os.exchanged_dem}, {"exchanged_fe", os.exchanged_fe}, {"last_work_dem", os.last_work_dem},
                {"last_work_fe", os.last_work_fe}};
  };
  int frame = 0;
  double reaction_sum = 0, load_sum = 0;
  std::vector<double> seat_force_sum(all.size(), 0.0);  // each flexible sleeper's rail pad force, summed over the samples
  std::int64_t samples = 0, first = 1;
  std::vector<double> frame_times;
  std::ofstream csv;
  if (resume_coupled) {
    sys.read_checkpoint(journal.checkpoint(resumed));
    body.restore(resumed.at("body"));
    if (!others.empty()) {
      const json& oj = resumed.at("others");
      if (oj.size() != others.size())
        throw std::runtime_error("coupled resume: the state in '" + o.resume_dir + "/resume.json' has " + std::to_string(oj.size()) +
                                 " other sleepers, the scene " + std::to_string(others.size()));
      for (std::size_t k = 0; k < others.size(); ++k) {
        OtherSleeper& os = others[k];
        os.body->restore(oj[k].at("body"));
        const json& l = oj[k].at("loop");
        os.settlement = l.at("settlement"), os.peak = l.at("peak"), os.peak_after = l.at("peak_after");
        os.contacts_max = l.at("contacts_max"), os.contacts_sum = l.at("contacts_sum");
        os.reaction_sum = l.at("reaction_sum"), os.load_sum = l.at("load_sum");
        os.exchanged_dem = l.at("exchanged_dem"), os.exchanged_fe = l.at("exchanged_fe");
        os.last_work_dem = l.at("last_work_dem"), os.last_work_fe = l.at("last_work_fe");
      }
    }
    const json& l = resumed.at("loop");
    if (rails) {
      rails->restore(resumed.at("rails"));
      seat_force_sum = l.at("seat_force_sum").get<std::vector<double>>();
      if (seat_force_sum.size() != all.size())
        throw std::runtime_error("coupled resume: the rails' state in '" + o.resume_dir + "/resume.json' does not fit this scene's sleepers");
    }
    first = l.at("step").get<std::int64_t>() + 1;
    reaction_sum = l.at("reaction_sum");
    load_sum = l.at("load_sum");
    samples = l.at("samples");
    sum.final_settlement = l.at("final_settlement");
    sum.peak_acceleration = l.at("peak_acceleration");
    contacts_max = l.at("contacts_max");
    contacts_sum = l.at("contacts_sum");
    peak_after = l.at("peak_after");
    last_t = l.at("last_t");
    exchanged_dem = l.value("exchanged_dem", 0.0), exchanged_fe = l.value("exchanged_fe", 0.0);
    last_work_dem = l.value("last_work_dem", 0.0), last_work_fe = l.value("last_work_fe", 0.0);
    base_down_max = l.value("base_down_max", 0.0);
    if (l.contains("forces_at_peak")) {
      sum.forces_at_peak = l.at("forces_at_peak");
      force_peak_load = l.at("force_peak_load");
    }
    if (tracker) {
      // The stones and their zero as chosen when the run began (a DEM scene's bed is rebuilt
      // unsettled before its checkpoint is read; states saved before they were kept are saved
      // beds', which are the same bed again).
      if (l.contains("point_members")) {
        tracker->set_members(l.at("point_members").get<std::vector<std::vector<int>>>(),
                             l.at("point_within").get<std::vector<std::size_t>>());
        point_z0 = l.at("point_z0").get<std::vector<double>>();
      }
      point_vz = l.at("point_vz").get<std::vector<double>>();
      point_amax = l.at("point_amax").get<std::vector<double>>();
      point_dmax = l.at("point_dmax").get<std::vector<double>>();
      if (point_z0.size() != tracker->points().size() || point_vz.size() != point_z0.size() || point_amax.size() != point_z0.size() || point_dmax.size() != point_z0.size())
        throw std::runtime_error("coupled resume: the monitoring points saved in '" + o.resume_dir + "/resume.json' do not fit this bed");
    }
    frame_times = l.at("frame_times").get<std::vector<double>>();
    for (double t : frame_times) {
      char name[64];
      std::snprintf(name, sizeof name, "particles_%05d.vtu", frame);
      pvd_p.add(t, name);
      std::snprintf(name, sizeof name, "sleeper_%05d.vtu", frame);
      pvd_s.add(t, name);
      for (auto& os : others) {
        std::snprintf(name, sizeof name, "%s_%05d.vtu", os.tag.c_str(), frame);
        os.pvd->add(t, name);
      }
      ++frame;
    }
    const auto bytes = l.at("csv_bytes").get<std::uintmax_t>();
    if (!fs::exists(csv_path) || fs::file_size(csv_path) < bytes)
      throw std::runtime_error("coupled resume: '" + csv_path.string() + "' is shorter than its saved state");
    fs::resize_file(csv_path, bytes);
    csv.open(csv_path, std::ios::app);
  } else {
    csv.open(csv_path);
    std::string h;
    for (const auto& [name, unit] : sum.columns) h += (h.empty() ? "" : ",") + name + (unit == "1" ? "" : "_" + unit);
    csv << h << "\n";
  }
  // A sleeper's settlement (the mean sinking of its bottom nodes), acceleration (at the top
  // centre) and contact count.
  const auto settlement_of = [&](const CoupledBody& b) {
    double settle = 0;
    for (int i : bottom_nodes) settle -= b.u()(3 * i + 2) / static_cast<double>(bottom_nodes.size());
    return settle;
  };
  const auto acceleration_of = [&](const CoupledBody& b) { return b.a().size() ? b.a()(3 * acc_node + 2) : 0.0; };
  const auto contacts_of = [&](const CoupledBody& b) { return static_cast<double>(sys.mesh_loads(b.dem_mesh()).size()); };
  auto sample = [&](double t) {
    const double settle = settlement_of(body), acc = acceleration_of(body), contacts = contacts_of(body);
    const double load = load_share * load_at(t), reaction = body.dem_resultant().z();
    csv << fmt17(t) << "," << fmt17(settle) << "," << fmt17(acc) << "," << fmt17(load) << "," << fmt17(reaction) << ","
        << contacts << "," << fmt17(body.work_dem()) << "," << fmt17(body.work_fe());
    if (tracker) {  // the stones' mean motion; acceleration as the change of velocity over a sample
      tracker->state(sys, pz, pvz);
      for (std::size_t p = 0; p < pz.size(); ++p) {
        const double disp = point_z0[p] - pz[p], pacc = t > last_t ? (pvz[p] - point_vz[p]) / (t - last_t) : 0.0;
        point_vz[p] = pvz[p];
        point_dmax[p] = std::max(point_dmax[p], disp);
        if (t >= peaks_after) point_amax[p] = std::max(point_amax[p], std::abs(pacc));
        csv << "," << fmt17(disp) << "," << fmt17(pacc);
      }
    }
    if (base_plane >= 0) {
      const double ub = sys.plane_displacement(base_plane);
      csv << "," << fmt17(ub);
      base_down_max = std::max(base_down_max, -ub);
    }
    if (load_lag > 0) csv << "," << fmt17(hydraulics(t));
    for (auto& os : others) {
      const CoupledBody& ob = *os.body;
      const double os_settle = settlement_of(ob), os_acc = acceleration_of(ob), os_contacts = contacts_of(ob);
      const double os_load = load_share * load_gain * (*os.hydraulics)(t), os_reaction = ob.dem_resultant().z();
      csv << "," << fmt17(os_settle) << "," << fmt17(os_acc) << "," << fmt17(os_load) << "," << fmt17(os_reaction) << "," << os_contacts;
      os.settlement = os_settle;
      os.peak = std::max(os.peak, std::abs(os_acc));
      if (t >= peaks_after) os.peak_after = std::max(os.peak_after, std::abs(os_acc));
      os.contacts_max = std::max(os.contacts_max, os_contacts);
      os.contacts_sum += os_contacts;
      os.reaction_sum += os_reaction;
      os.load_sum += os_load;
      os.exchanged_dem += std::abs(ob.work_dem() - os.last_work_dem), os.exchanged_fe += std::abs(ob.work_fe() - os.last_work_fe);
      os.last_work_dem = ob.work_dem(), os.last_work_fe = ob.work_fe();
    }
    if (rails) {
      double defl = 0;
      int count = 0;
      for (std::size_t q = 0; q < rails->seats().size(); ++q)
        if (rails->seats()[q].sleeper == 0) defl += rails->deflection(static_cast<int>(q)), ++count;
      const double f0 = rails->seat_force(0, body.u(), body.v());
      csv << "," << fmt17(defl / std::max(1, count)) << "," << fmt17(f0);
      seat_force_sum[0] += f0;
      for (std::size_t q = 0; q < others.size(); ++q) {
        const double f = rails->seat_force(static_cast<int>(q + 1), others[q].body->u(), others[q].body->v());
        csv << "," << fmt17(f);
        seat_force_sum[q + 1] += f;
      }
    }
    csv << "\n" << std::flush;
    last_t = t;
    sum.final_settlement = settle;
    sum.peak_acceleration = std::max(sum.peak_acceleration, std::abs(acc));
    if (t >= peaks_after) peak_after = std::max(peak_after, std::abs(acc));
    if (from_saved && load > force_peak_load) {  // the force network under the sleeper at the largest load so far
      force_peak_load = load;
      const auto& sec = saved.options.section;
      const double xc = saved.sleepers[static_cast<std::size_t>(saved_sleeper)].x_centre, hl = 0.5 * sec.sleeper_length;
      sum.forces_at_peak = {{"time_s", t}, {"load_N", load},
                            {"layers", probes::to_json(probes::forces_by_depth(sys, xc - 0.5 * sec.sleeper_width, xc + 0.5 * sec.sleeper_width,
                                                                                half ? 0.0 : -hl, hl, top, sec.depth_below_sleeper, 7))}};
    }
    contacts_max = std::max(contacts_max, contacts);
    contacts_sum += contacts;
    exchanged_dem += std::abs(body.work_dem() - last_work_dem), exchanged_fe += std::abs(body.work_fe() - last_work_fe);
    last_work_dem = body.work_dem(), last_work_fe = body.work_fe();
    reaction_sum += reaction;
    load_sum += load;
    ++samples;
    if (o.on_sample) o.on_sample(sys);
    if (vtu) {
      char name[64];
      std::snprintf(name, sizeof name, "particles_%05d.vtu", frame);
      dem::write_particles_vtu(sys, (out / name).string());
      pvd_p.add(t, name);
      std::snprintf(name, sizeof name, "sleeper_%05d.vtu", frame);
      mfbd::write_hex_vtu(body.mesh(), body.u(), body.v(), body.a(), (out / name).string());
      pvd_s.add(t, name);
      for (auto& os : others) {
        std::snprintf(name, sizeof name, "%s_%05d.vtu", os.tag.c_str(), frame);
        mfbd::write_hex_vtu(os.body->mesh(), os.body->u(), os.body->v(), os.body->a(), (out / name).string());
        os.pvd->add(t, name);
      }
      frame_times.push_back(t);
      ++frame;
    }
  };
  auto save = [&](std::int64_t k) {
    csv.flush();
    json loop{{"step", k}, {"reaction_sum", reaction_sum}, {"load_sum", load_sum}, {"samples", samples},
              {"final_settlement", sum.final_settlement}, {"peak_acceleration", sum.peak_acceleration},
              {"frame_times", frame_times}, {"csv_bytes", static_cast<std::uintmax_t>(csv.tellp())},
              {"contacts_max", contacts_max}, {"contacts_sum", contacts_sum}, {"peak_after", peak_after}, {"last_t", last_t},
              {"exchanged_dem", exchanged_dem}, {"exchanged_fe", exchanged_fe}, {"last_work_dem", last_work_dem}, {"last_work_fe", last_work_fe},
              {"forces_at_peak", sum.forces_at_peak}, {"force_peak_load", force_peak_load},
              {"point_vz", point_vz}, {"point_amax", point_amax}, {"point_dmax", point_dmax}, {"base_down_max", base_down_max}};
    if (tracker) loop["point_members"] = tracker->members(), loop["point_within"] = tracker->within_radius(), loop["point_z0"] = point_z0;
    json state{{"stage", "coupled"}, {"detail", "coupling step " + std::to_string(k) + " of " + std::to_string(steps)},
               {"simulated_s", body.time()}, {"placement", {{"top", top}, {"fastest", fastest}, {"set_aside", sum.stones_set_aside}}}, {"body", body.state()},
               {"loop", loop}};
    if (rails) state["rails"] = rails->state(), state["loop"]["seat_force_sum"] = seat_force_sum;
    if (!others.empty()) {
      state["others"] = json::array();
      for (const auto& os : others) state["others"].push_back({{"sleeper", os.number}, {"body", os.body->state()}, {"loop", other_loop(os)}});
    }
    journal.save(state, sys);
  };
  if (!resume_coupled) sample(0.0);
  double wall_rails = 0;  // this session's (the MFBD side's wall time counts it)
  std::vector<const Vec*> sleeper_u, sleeper_v;
  for (const CoupledBody* b : all) sleeper_u.push_back(&b->u()), sleeper_v.push_back(&b->v());
  for (std::int64_t k = first; k <= steps; ++k) {
    if (rails) {  // the rails first, to t + Δt, on the sleepers' seats at t (u(), v() before a body's first step are its zeros)
      const auto tr = Clock::now();
      for (std::size_t q = 0; q < all.size(); ++q) sleeper_u[q] = &all[q]->u(), sleeper_v[q] = &all[q]->v();
      rails->step(sleeper_u, sleeper_v);
      wall_rails += std::chrono::duration<double>(Clock::now() - tr).count();
    }
    // The sphere pairs' forces are read only by the force layers at a sample (from a saved bed).
    const bool sample_due = k % every == 0 || k == steps;
    sys.keep_contact_forces(from_saved && sample_due);
    step_bodies(all);
    sys.keep_contact_forces(true);
    if (sample_due) sample(body.time());
    if (o.on_progress) o.on_progress(k, steps, body.time(), "coupled");
    if (k == steps) break;
    const bool stop = o.should_stop && o.should_stop();
    if (stop || (o.checkpoint_every > 0 && k % o.checkpoint_every == 0)) save(k);
    if (stop) throw CoupledRunStopped("stopped at coupling step " + std::to_string(k));
  }
  csv.close();
  sum.sim_time = body.time();
  sum.mean_reaction = samples ? reaction_sum / samples : 0.0;
  sum.mean_load = samples ? load_sum / samples : 0.0;
  sum.contacts_max = contacts_max;
  sum.contacts_mean = samples ? contacts_sum / static_cast<double>(samples) : 0.0;
  sum.peaks_after = peaks_after;
  sum.peak_acceleration_after = peak_after;
  if (program) sum.program = program->to_json();
  if (tracker) {
    tracker->state(sys, pz, pvz);
    sum.points = json::array();
    for (std::size_t p = 0; p < pz.size(); ++p) {
      const auto& mp = tracker->points()[p];
      sum.points.push_back({{"point", mp.name}, {"sleeper", mp.sleeper}, {"depth_m", mp.depth},
                            {"stones_depth_m", sum.placed_at - point_z0[p]}, {"stones_within_radius", tracker->within_radius(p)},
                            {"position_m", {mp.position.x(), mp.position.y(), mp.position.z()}}, {"stones", tracker->stones(p)},
                            {"peak_acceleration_m_s2", point_amax[p]}, {"max_displacement_m", point_dmax[p]},
                            {"final_displacement_m", point_z0[p] - pz[p]}});
    }
  }
  if (base_plane >= 0) {
    sum.subgrade["max_downward_displacement_m"] = base_down_max;
    sum.subgrade["final_displacement_m"] = sys.plane_displacement(base_plane);
    sum.subgrade["engaged_under_N"] = sys.plane_preload(base_plane);
  }
  sum.work_dem = body.work_dem();
  sum.work_fe = body.work_fe();
  sum.refactorisations = body.refactorisations();
  sum.interface_solver = !co.implicit_interface ? "none (explicit interface)" : co.direct_interface ? "direct" : "iterative";
  if (const mfbd::ModalDynamics* md = body.modal()) {
    sum.mfbd_modes = md->modes();
    sum.mfbd_highest_mode_hz = md->highest_mode_hz();
    sum.mfbd_columns = md->cached_columns();
    sum.mfbd_spread_shapes = md->spread_shapes();
  }
  sum.direct_steps = body.direct_steps();
  sum.direct_dofs_mean = body.direct_steps() > 0 ? static_cast<double>(body.direct_dofs()) / static_cast<double>(body.direct_steps()) : 0.0;
  sum.direct_dofs_max = body.direct_dofs_max();
  sum.direct_fallbacks = body.direct_fallbacks();
  {
    const double steps = std::round(body.time() / fe_dt);
    sum.solver_iterations = steps > 0 ? static_cast<double>(body.solver_iterations()) / steps : 0.0;
  }
  sum.work_exchanged = std::max(exchanged_dem, exchanged_fe);
  sum.wall_dem = body.wall_dem_s();  // the DEM's steps are counted on the main body (step_bodies)
  sum.wall_fe = body.wall_fe_s();
  sum.wall_transfer = body.wall_transfer_s();
  // Every flexible sleeper, the main one first; `actuator` where a stage of the program drives it.
  const auto drives = [&](int a) {
    if (!program || a < 0) return false;
    for (const auto& st : program->stages)
      if (st.type != "rest" && st.active[static_cast<std::size_t>(a)]) return true;
    return false;
  };
  sum.sleepers = json::array();
  sum.sleepers.push_back({{"sleeper", bed_numbers.at(static_cast<std::size_t>(std::max(0, saved_sleeper)))}, {"main", true},
                          {"actuator", drives(actuator) ? json("F" + std::to_string(actuator + 3)) : json()},
                          {"final_settlement_m", sum.final_settlement}, {"peak_acceleration_m_s2", sum.peak_acceleration},
                          {"peak_acceleration_after_m_s2", peak_after}, {"mean_bed_reaction_N", sum.mean_reaction},
                          {"mean_load_N", sum.mean_load}, {"contacts", {{"max", contacts_max}, {"mean", sum.contacts_mean}}},
                          {"interface_work_dem_J", sum.work_dem}, {"interface_work_fe_J", sum.work_fe},
                          {"interface_work_exchanged_J", sum.work_exchanged}, {"interface_exchange_error", sum.interface_exchange_error()},
                          {"interface_direct_steps", body.direct_steps()}, {"interface_direct_fallbacks", body.direct_fallbacks()},
                          {"interface_refactorisations", body.refactorisations()}});
  if (rails) sum.sleepers.back()["mean_rail_seat_force_N"] = samples ? seat_force_sum[0] / static_cast<double>(samples) : 0.0;
  if (from_saved) sum.sleepers.back()["hanging_gap_m"] = hanging_gaps.front();
  for (std::size_t q = 0; q < others.size(); ++q) {
    const auto& os = others[q];
    const CoupledBody& ob = *os.body;
    sum.wall_fe += ob.wall_fe_s();
    sum.wall_transfer += ob.wall_transfer_s();
    const double ns = static_cast<double>(std::max<std::int64_t>(1, samples));
    const double ex = std::max(os.exchanged_dem, os.exchanged_fe);
    sum.sleepers.push_back({{"sleeper", os.number}, {"main", false}, {"actuator", drives(os.actuator) ? json("F" + std::to_string(os.number)) : json()},
                            {"final_settlement_m", os.settlement}, {"peak_acceleration_m_s2", os.peak},
                            {"peak_acceleration_after_m_s2", os.peak_after}, {"mean_bed_reaction_N", os.reaction_sum / ns},
                            {"mean_load_N", os.load_sum / ns}, {"contacts", {{"max", os.contacts_max}, {"mean", os.contacts_sum / ns}}},
                            {"interface_work_dem_J", ob.work_dem()}, {"interface_work_fe_J", ob.work_fe()},
                            {"interface_work_exchanged_J", ex}, {"interface_exchange_error", exchange_error(ob.work_dem(), ob.work_fe(), ex)},
                            {"interface_direct_steps", ob.direct_steps()}, {"interface_direct_fallbacks", ob.direct_fallbacks()},
                            {"interface_refactorisations", ob.refactorisations()}});
    if (rails) sum.sleepers.back()["mean_rail_seat_force_N"] = seat_force_sum[q + 1] / ns;
    sum.sleepers.back()["hanging_gap_m"] = hanging_gaps[q + 1];
  }
  if (rails) {
    sum.wall_fe += wall_rails;
    sum.rails["final_deflection_m"] = json::array();
    for (std::size_t q = 0; q < rails->seats().size(); ++q) sum.rails["final_deflection_m"].push_back(rails->deflection(static_cast<int>(q)));
  }
  sum.files = {(out / "series.csv").string()};
  if (vtu) {
    sum.files.push_back((out / "particles.pvd").string());
    sum.files.push_back((out / "sleeper.pvd").string());
    for (const auto& os : others) sum.files.push_back((out / (os.tag + ".pvd")).string());
  }
  sum.builds = journal.builds_of_run();
  write_file_atomic((out / "summary.json").string(), sum.to_json().dump(2) + "\n");
  sum.files.push_back((out / "summary.json").string());
  journal.clear();
  return sum;
}

}  // namespace bedtwin::coupling
