#include "solver/mfbd/verification.h"

#include <cmath>
#include <random>
#include <string>

#include "solver/mfbd/beam_theory.h"
#include "solver/mfbd/model.h"
#include "solver/mfbd/pad.h"
#include "solver/mfbd/rail.h"

namespace bedtwin::mfbd {

namespace {

using verify::absolute;
using verify::relative;
using verify::Result;

const Elastic kC60{36e9, 0.2, 2500.0};  // [literature] paper.md

// A prismatic concrete bar with the sleeper's size, for the closed-form beam references.
constexpr double kL = 2.6, kB = 0.30, kH = 0.20;

BeamSection bar_section() {
  const double G = kC60.youngs_modulus / (2 * (1 + kC60.poisson_ratio));
  return {kC60.youngs_modulus, G, kC60.density, kB * kH, kB * kH * kH * kH / 12, cowper_rectangle(kC60.poisson_ratio)};
}

// Mass-weighted share of a mode's motion in z.
double vertical_share(const Vec& phi, const SpMat& M) {
  Vec z = Vec::Zero(phi.size());
  for (int i = 2; i < phi.size(); i += 3) z(i) = phi(i);
  return z.dot(M * z) / phi.dot(M * phi);
}

// The first `count` vertical bending frequencies of the free–free bar meshed nx × ny × nz.
std::vector<double> bar_bending_hz(int nx, int ny, int nz, Hex8Formulation f, int count) {
  const HexMesh m = box_mesh(kL, kB, kH, nx, ny, nz);
  const Assembled a = assemble(m, {kC60}, f);
  const Modes modes = lowest_modes(a.K, a.M, 6 + 3 * count + 4, -std::pow(2 * M_PI * 1.0, 2));
  const Vec hz = modes.frequency_hz();
  std::vector<double> out;
  for (int k = 0; k < hz.size() && static_cast<int>(out.size()) < count; ++k)
    if (hz(k) > 1.0 && vertical_share(modes.shapes.col(k), a.M) > 0.9) out.push_back(hz(k));
  return out;
}

std::vector<Result> patch_test() {
  // A 2×2×2 block whose inner nodes are moved off the grid: a linear displacement field on the
  // boundary must be reproduced exactly inside (constant strain), by both formulations.
  HexMesh m = box_mesh(1.0, 1.0, 1.0, 2, 2, 2);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> d(-0.12, 0.12);
  for (Vec3& x : m.nodes) {
    const bool inner_x = std::abs(x.x() - 0.5) < 1e-9, inner_y = std::abs(x.y()) < 1e-9, inner_z = std::abs(x.z() - 0.5) < 1e-9;
    if (inner_x) x.x() += d(rng);
    if (inner_y) x.y() += d(rng);
    if (inner_z) x.z() += d(rng);
  }
  Eigen::Matrix3d A;
  A << 1e-3, 2e-4, -3e-4, 5e-4, -8e-4, 1e-4, -2e-4, 3e-4, 6e-4;
  std::vector<Result> out;
  for (auto f : {Hex8Formulation::kStandard, Hex8Formulation::kIncompatible}) {
    const Assembled a = assemble(m, {kC60}, f);
    const int n = static_cast<int>(a.K.rows());
    std::vector<char> fixed(n, 0);
    Vec u = Vec::Zero(n);
    int inner = -1;
    for (int i = 0; i < static_cast<int>(m.nodes.size()); ++i) {
      const Vec3& x = m.nodes[i];
      const bool boundary = std::abs(x.x()) < 1e-9 || std::abs(x.x() - 1) < 1e-9 || std::abs(x.y() + 0.5) < 1e-9 ||
                            std::abs(x.y() - 0.5) < 1e-9 || std::abs(x.z()) < 1e-9 || std::abs(x.z() - 1) < 1e-9;
      if (!boundary) {
        inner = i;
        continue;
      }
      const Vec3 ui = A * x;
      for (int c = 0; c < 3; ++c) {
        fixed[3 * i + c] = 1;
        u(3 * i + c) = ui(c);
      }
    }
    const Vec sol = solve_static(a.K, Vec::Zero(n), fixed, u);
    const Vec3 exact = A * m.nodes[inner];
    const double err = (sol.segment<3>(3 * inner) - exact).norm();
    out.push_back(absolute(std::string("mfbd/hex8_patch_test/") + (f == Hex8Formulation::kStandard ? "standard" : "incompatible"),
                           "linear displacement field reproduced at a distorted inner node (constant-strain patch test)", 0.0,
                           err, 1e-12, "m"));
  }
  return out;
}

std::vector<Result> cantilever() {
  // Tip load on a clamped bar: δ = PL³/(3EI) + PL/(κGA) (Timoshenko beam).
  const BeamSection s = bar_section();
  const double P = 1e4;
  const double ref = P * kL * kL * kL / (3 * s.E * s.inertia) + P * kL / (s.shear_coefficient * s.G * s.area);
  std::vector<Result> out;
  const HexMesh m = box_mesh(kL, kB, kH, 26, 3, 4);
  const Assembled a = assemble(m, {kC60}, Hex8Formulation::kIncompatible);
  const int n = static_cast<int>(a.K.rows());
  std::vector<char> fixed(n, 0);
  Vec F = Vec::Zero(n);
  const auto root = m.nodes_where([](const Vec3& x) { return std::abs(x.x()) < 1e-9; });
  const auto tip = m.nodes_where([](const Vec3& x) { return std::abs(x.x() - kL) < 1e-9; });
  for (int i : root)
    for (int c = 0; c < 3; ++c) fixed[3 * i + c] = 1;
  for (int i : tip) F(3 * i + 2) = -P / static_cast<double>(tip.size());
  const Vec u = solve_static(a.K, F, fixed);
  double w = 0;
  for (int i : tip) w -= u(3 * i + 2) / static_cast<double>(tip.size());
  out.push_back(relative("mfbd/cantilever_tip_deflection", "Timoshenko beam PL^3/(3EI) + PL/(kGA), 26x3x4 incompatible-mode hex8",
                         ref, w, 0.02, "m"));
  return out;
}

std::vector<Result> free_free() {
  const auto ref = timoshenko_free_free_hz(bar_section(), kL, 2);
  std::vector<Result> out;
  const auto coarse = bar_bending_hz(13, 2, 2, Hex8Formulation::kIncompatible, 2);
  const auto fine = bar_bending_hz(52, 4, 4, Hex8Formulation::kIncompatible, 2);
  for (int k = 0; k < 2; ++k) {
    const std::string mode = "bending_" + std::to_string(k + 1);
    out.push_back(relative("mfbd/free_free_bar/" + mode + "/coarse_13x2x2",
                           "Timoshenko free-free beam frequency (shear + rotary inertia), 2.6 x 0.3 x 0.2 m C60", ref[k],
                           coarse[k], 0.06, "Hz"));
    out.push_back(relative("mfbd/free_free_bar/" + mode + "/fine_52x4x4", "the same, finer mesh (converges toward Timoshenko)",
                           ref[k], fine[k], 0.015, "Hz"));
  }
  return out;
}

std::vector<Result> sleeper_mass() {
  const HexMesh m = sleeper_mesh(SleeperGeometry{});
  const double mass = m.volume() * kC60.density;
  return {absolute("mfbd/type3_sleeper/mass", "type III sleeper 340-360 kg [literature], 58x7x3 = 1218 elements as in the study",
                   350.0, mass, 10.0, "kg"),
           absolute("mfbd/type3_sleeper/elements", "the study's sleeper mesh: 1218 hex8 elements [paper]", 1218.0,
                    static_cast<double>(m.elements.size()), 0.0, "")};
}

std::vector<Result> pad() {
  const PadSpec p;
  const PadCalibration c = calibrate_pad(SleeperGeometry{}, p);
  std::vector<Result> out;
  out.push_back(relative("mfbd/usp/hex8_stiffness", "80 kN/mm pad [paper]: 11 mm hex8 layer, modulus from the uniaxial-strain "
                                                    "estimate corrected for the free edges",
                         p.stiffness, c.stiffness, 0.01, "N/m"));
  out.push_back(relative("mfbd/usp/uniaxial_estimate", "the uniaxial-strain estimate alone is within 5 % (edges bulge)",
                         p.stiffness, c.estimate_stiffness, 0.05, "N/m"));
  // The spring-bed alternative: the springs of the sleeper's bottom nodes add up to the pad.
  const HexMesh m = sleeper_mesh(SleeperGeometry{});
  Assembled a = assemble(m, {kC60});
  SpMat K0 = a.K;
  add_spring_bed(a.K, m, 0.0, p.stiffness);
  Vec uz = Vec::Zero(a.K.rows());
  for (int i = 2; i < uz.size(); i += 3) uz(i) = 1.0;
  out.push_back(relative("mfbd/usp/spring_bed_stiffness", "80 kN/mm [paper] as springs at the bottom nodes (tributary areas)",
                         p.stiffness, uz.dot((a.K - K0) * uz), 1e-12, "N/m"));
  // The study's joint: the pad a layer of its own under the sleeper, joined by vertical springs.
  SleeperGeometry gp;
  gp.pad_thickness = p.thickness;
  HexMesh split = sleeper_mesh(gp);
  const SprungPad sp = split_pad(split, gp, p);
  out.push_back(relative("mfbd/usp/sprung_stiffness", "80 kN/mm [paper] as the study's joint: a stiff 11 mm hex8 layer on "
                                                      "vertical springs under the sleeper's bottom nodes, in series",
                         p.stiffness, sprung_pad_stiffness(split, sp), 0.01, "N/m"));
  return out;
}

std::vector<Result> winkler() {
  // The bar on a Winkler bed (the pad's bedding modulus, 80 kN/mm over 0.78 m²) with 100 kN at
  // each rail seat, against Hetényi's closed form.
  const BeamSection s = bar_section();
  const double bedding = 80e6 / 0.78;  // N/m³ [derived] paper.md
  const double P = 1e5, x1 = 0.5 * kL - 0.754, x2 = 0.5 * kL + 0.754;
  const WinklerBeam beam(s.E * s.inertia, bedding * kB, kL, {x1, x2}, {P, P});
  const HexMesh m = box_mesh(kL, kB, kH, 52, 4, 4);
  Assembled a = assemble(m, {kC60});
  add_spring_bed(a.K, m, 0.0, bedding * kL * kB);
  const int n = static_cast<int>(a.K.rows());
  Vec F = Vec::Zero(n);
  for (double x : {x1, x2}) {
    // The node line nearest the rail seat on the top face carries the load.
    double best = 1e9;
    for (const Vec3& p : m.nodes) best = std::min(best, std::abs(p.x() - x));
    const auto line = m.nodes_where([&](const Vec3& p) { return std::abs(std::abs(p.x() - x) - best) < 1e-9 && std::abs(p.z() - kH) < 1e-9; });
    for (int i : line) F(3 * i + 2) = -P / static_cast<double>(line.size());
  }
  const Vec u = solve_static(a.K, F, std::vector<char>(n, 0));
  auto fe_deflection = [&](double x) {  // mean of the bottom nodes at the grid line nearest x
    double best = 1e9;
    for (const Vec3& p : m.nodes) best = std::min(best, std::abs(p.x() - x));
    const auto line = m.nodes_where([&](const Vec3& p) { return std::abs(std::abs(p.x() - x) - best) < 1e-9 && std::abs(p.z()) < 1e-9; });
    double w = 0, xs = 0;
    for (int i : line) {
      w -= u(3 * i + 2) / static_cast<double>(line.size());
      xs += m.nodes[i].x() / static_cast<double>(line.size());
    }
    return std::pair{w, xs};
  };
  std::vector<Result> out;
  const auto [wr, xr] = fe_deflection(x1);
  out.push_back(relative("mfbd/winkler_bar/rail_seat_deflection",
                         "Hetényi: free-free beam on a Winkler foundation, two 100 kN rail-seat loads", beam.deflection(xr), wr,
                         0.03, "m"));
  const auto [wc, xc] = fe_deflection(0.5 * kL);
  out.push_back(relative("mfbd/winkler_bar/centre_deflection", "Hetényi, at the centre", beam.deflection(xc), wc, 0.03, "m"));
  // The closed form itself: the foundation carries the loads.
  double reaction = 0;
  const int N = 4000;
  for (int k = 0; k < N; ++k) reaction += bedding * kB * beam.deflection((k + 0.5) * kL / N) * kL / N;
  out.push_back(relative("mfbd/winkler_bar/closed_form_equilibrium", "foundation reaction = applied loads", 2 * P, reaction,
                         1e-6, "N"));
  return out;
}

struct State {
  double u, v, a;
};

// One undamped oscillator integrated with parameters p; returns the state after `steps`.
State sdof(double omega, double dt, AlphaParameters p, int steps, double u0 = 1.0) {
  SpMat M(1, 1), K(1, 1), C(1, 1);
  M.insert(0, 0) = 1.0;
  K.insert(0, 0) = omega * omega;
  LinearDynamics d(M, C, K, {0}, dt, p);
  d.set_state(Vec::Constant(1, u0), Vec::Zero(1), Vec::Zero(1));
  for (int k = 0; k < steps; ++k) d.step(Vec::Zero(1));
  return {d.u()(0), d.v()(0), d.a()(0)};
}

std::vector<Result> time_integration() {
  std::vector<Result> out;
  const double w = 2 * M_PI * 10.0, T = 0.1;
  {
    // Average acceleration is the trapezoidal rule: u_n = cos(n·2·atan(ωΔt/2)) exactly, no decay.
    const double dt = T / 20;
    const int n = 100;
    const double exact = std::cos(n * 2 * std::atan(w * dt / 2));
    out.push_back(absolute("mfbd/newmark/sdof_discrete_exact",
                           "average acceleration: u_n = cos(2n atan(w dt/2)) (trapezoidal rule, no numerical damping)", exact,
                           sdof(w, dt, AlphaParameters::newmark_average_acceleration(), n).u, 1e-12, "m"));
  }
  {
    // Second order: halving Δt divides the error against cos(ωt) by 4 (at t = 1.025 s, where the
    // phase error shows fully: sin ωt = ±1).
    auto err = [&](double dt) {
      const int n = static_cast<int>(std::lround(1.025 / dt));
      return std::abs(sdof(w, dt, AlphaParameters::newmark_average_acceleration(), n).u - std::cos(w * n * dt));
    };
    out.push_back(relative("mfbd/newmark/second_order", "error(dt)/error(dt/2) = 4 for a second-order method", 4.0,
                           err(T / 200) / err(T / 400), 0.02, ""));
  }
  {
    // Energy of an undamped free–free sleeper (random initial velocity) stays constant.
    SleeperGeometry g;
    g.nx = 20;
    g.ny = 3;
    g.nz = 2;
    const HexMesh m = sleeper_mesh(g);
    const Assembled a = assemble(m, {kC60});
    const int n = static_cast<int>(a.K.rows());
    std::mt19937 rng(3);
    std::normal_distribution<double> nd(0.0, 1e-3);
    Vec v0(n);
    for (int i = 0; i < n; ++i) v0(i) = nd(rng);
    LinearDynamics d(a.M, SpMat(n, n), a.K, std::vector<char>(n, 0), 2e-5);
    d.set_state(Vec::Zero(n), v0, Vec::Zero(n));
    const double e0 = d.kinetic_energy() + d.strain_energy();
    for (int k = 0; k < 400; ++k) d.step(Vec::Zero(n));
    out.push_back(absolute("mfbd/newmark/energy_conservation",
                           "undamped free-free sleeper, 400 steps: (E - E0)/E0 (average acceleration conserves energy)", 0.0,
                           (d.kinetic_energy() + d.strain_energy() - e0) / e0, 1e-9, ""));
  }
  // Spectral radius at ωΔt → ∞: ρ∞ for generalized-α, (1 + α)/(1 − α) for HHT-α. The
  // amplification matrix is built column by column from one step of unit states.
  auto radius = [&](AlphaParameters p) {
    const double wd = 1e6;  // ωΔt
    SpMat M(1, 1), K(1, 1), C(1, 1);
    M.insert(0, 0) = 1.0;
    K.insert(0, 0) = wd * wd;
    LinearDynamics d(M, C, K, {0}, 1.0, p);
    Eigen::Matrix3d A;
    for (int c = 0; c < 3; ++c) {
      Eigen::Vector3d x = Eigen::Vector3d::Zero();
      x(c) = 1.0;
      // Scaled state (ω²u, ωv, a) keeps the matrix well conditioned.
      d.set_raw_state(Vec::Constant(1, x(0) / (wd * wd)), Vec::Constant(1, x(1) / wd), Vec::Constant(1, x(2)), Vec::Zero(1), 0.0);
      d.step(Vec::Zero(1));
      A.col(c) << wd * wd * d.u()(0), wd * d.v()(0), d.a()(0);
    }
    return A.eigenvalues().cwiseAbs().maxCoeff();
  };
  out.push_back(relative("mfbd/generalized_alpha/rho_inf_0.8", "Chung & Hulbert 1993: spectral radius at infinite frequency",
                         0.8, radius(AlphaParameters::from_rho_inf(0.8)), 1e-4, ""));
  out.push_back(relative("mfbd/hht/rho_inf_alpha_-0.1", "Hilber, Hughes & Taylor 1977: (1+a)/(1-a) at infinite frequency",
                         0.9 / 1.1, radius(AlphaParameters::hht(-0.1)), 1e-4, ""));
  {
    // Low frequencies keep their amplitude under HHT-α (second order accurate).
    const double dt = T / 100;
    const auto d = sdof(w, dt, AlphaParameters::hht(-0.1), 100);
    const double amp = std::sqrt(std::pow(d.u, 2) + std::pow(d.v / w, 2));
    out.push_back(relative("mfbd/hht/low_frequency_amplitude", "HHT a=-0.1, w dt = 0.063, after 10 periods: amplitude kept", 1.0,
                           amp, 0.01, "m"));
  }
  return out;
}

std::vector<Result> shape_function_transfer() {
  // Point forces inside a distorted element, spread to its nodes by N_i at the inverse-mapped
  // natural coordinates: the nodal forces have the same resultant and moment.
  ElementNodes x;
  for (int i = 0; i < 8; ++i) x[i] = 0.5 * (kHex8Natural[i] + Vec3(1, 1, 1));
  x[6] += Vec3(0.1, 0.05, 0.08);
  x[1] += Vec3(0.04, -0.03, 0.0);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-0.9, 0.9), f(-1e3, 1e3);
  Vec3 F = Vec3::Zero(), Mo = Vec3::Zero(), Fn = Vec3::Zero(), Mn = Vec3::Zero();
  double worst_xi = 0;
  std::array<Vec3, 8> nodal;
  nodal.fill(Vec3::Zero());
  for (int k = 0; k < 50; ++k) {
    const Vec3 xi0(u(rng), u(rng), u(rng));
    const auto n0 = hex8_shape(xi0);
    Vec3 p = Vec3::Zero();
    for (int i = 0; i < 8; ++i) p += n0[i] * x[i];
    Vec3 xi;
    if (!hex8_natural_coordinates(x, p, xi)) return {absolute("mfbd/shape_function_transfer/inverse_map", "converges", 0, 1, 0)};
    worst_xi = std::max(worst_xi, (xi - xi0).norm());
    const Vec3 force(f(rng), f(rng), f(rng));
    F += force;
    Mo += p.cross(force);
    const auto n = hex8_shape(xi);
    for (int i = 0; i < 8; ++i) nodal[i] += n[i] * force;
  }
  for (int i = 0; i < 8; ++i) {
    Fn += nodal[i];
    Mn += x[i].cross(nodal[i]);
  }
  return {absolute("mfbd/shape_function_transfer/inverse_map", "natural coordinates recovered from the physical point", 0.0,
                   worst_xi, 1e-12, ""),
          absolute("mfbd/shape_function_transfer/force", "resultant of nodal forces = resultant of point forces (Eq. 9)", 0.0,
                   (Fn - F).norm(), 1e-9, "N"),
          absolute("mfbd/shape_function_transfer/moment",
                   "moment of nodal forces = moment of point forces about the origin (trilinear N reproduces x)", 0.0,
                   (Mn - Mo).norm(), 1e-9, "N m")};
}

// The CHN60 rail (rail.h): simply supported under an off-centre point load, exact for nodal
// loads (w = P a² b² / (3 EI L); measured 8.3e-10 off it, the give of its stiff end supports); on
// rail pads of 65 MN/m every 600 mm under a 100 kN wheel load
// over one sleeper against Zimmermann's continuous approximation (a discrete support differs
// from it; measured 0.5 % below, bound 1 %).
std::vector<Result> rail() {
  const RailSection s;
  const double L = 3.0, P = 1e5, a = L / 3.0, b = L - a;
  const RailOnSupports beam(s, L, 12, {{0.0, 1e16}, {L, 1e16}});
  const Vec u = beam.static_deflection({{a, P}});
  std::vector<Result> out;
  out.push_back(relative("mfbd/rail/simply_supported_deflection", "P a^2 b^2 / (3 EI L), 12 Hermite elements", P * a * a * b * b / (3 * s.EI() * L),
                         u(RailOnSupports::w_dof(beam.node_at(a))), 1e-8, "m"));
  const double spacing = 0.6, k = 65e6;
  const int bays = 30;
  std::vector<RailSupport> sup;
  for (int i = 0; i <= bays; ++i) sup.push_back({i * spacing, k, 75e3});
  const RailOnSupports track(s, bays * spacing, 6 * bays, sup);
  const Vec w = track.static_deflection({{15 * spacing, P}});
  const ZimmermannRail z(s.EI(), k, spacing);
  out.push_back(relative("mfbd/rail/zimmermann_deflection", "Zimmermann: w0 = P beta a / (2 k), CHN60 on 65 MN/m pads at 600 mm",
                         P * z.deflection_per_N, w(RailOnSupports::w_dof(track.node_at(15 * spacing))), 0.01, "m"));
  out.push_back(relative("mfbd/rail/zimmermann_share", "Zimmermann: the loaded seat carries beta a / 2 of the load", z.support_share,
                         track.support_forces(w)[15] / P, 0.01));
  return out;
}

}  // namespace

std::vector<verify::Case> verification_cases() {
  return {{"mfbd/hex8_patch_test", patch_test},
          {"mfbd/cantilever", cantilever},
          {"mfbd/free_free_bar", free_free},
          {"mfbd/type3_sleeper", sleeper_mass},
          {"mfbd/usp", pad},
          {"mfbd/winkler_bar", winkler},
          {"mfbd/time_integration", time_integration},
          {"mfbd/shape_function_transfer", shape_function_transfer},
          {"mfbd/rail", rail}};
}

}  // namespace bedtwin::mfbd
