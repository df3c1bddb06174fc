#include "analysis/track_model.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>

namespace bedtwin::analysis {
namespace {

constexpr int kSleepers = 7;

// A spring-dashpot between DOFs a and b (b < 0: the fixed base).
struct Link {
  int a, b;
  double k, c;
};

struct Assembly {
  int n = 0;
  Eigen::VectorXd m;  // diagonal mass
  Eigen::MatrixXd K, C;
  int rail = 0, sleeper = 7, ballast = 14, subgrade = -1, zener = -1;
  int gap_link = -1;  // index into links of the gapped sleeper–ballast link
  std::vector<Link> links;
};

void add_link(Eigen::MatrixXd& K, Eigen::MatrixXd& C, const Link& l, double scale = 1.0) {
  auto add = [&](Eigen::MatrixXd& A, double v) {
    A(l.a, l.a) += v;
    if (l.b >= 0) {
      A(l.b, l.b) += v;
      A(l.a, l.b) -= v;
      A(l.b, l.a) -= v;
    }
  };
  add(K, scale * l.k);
  add(C, scale * l.c);
}

// Zener pad from its static stiffness, dynamic/static ratio R > 1 and loss factor η at ω:
// K*(ω) = k∞ + k1·(iωτ)/(1 + iωτ), τ = c1/k1; Re K* = R·k∞, Im K* = η·R·k∞.
void zener_branch(double k_inf, double R, double eta, double omega, double* k1, double* c1) {
  const double x = (R - 1.0) / (eta * R);  // ωτ
  *k1 = k_inf * (R - 1.0) * (1.0 + x * x) / (x * x);
  *c1 = *k1 * x / omega;
}

Assembly assemble(const ModelParameters& p, const Extensions& e, double omega_main) {
  Assembly A;
  int n = 3 * kSleepers;
  if (e.subgrade) A.subgrade = n, n += kSleepers;
  const bool ve = e.usp_viscoelastic && p.usp;
  if (ve) A.zener = n, n += kSleepers;
  A.n = n;
  A.m = Eigen::VectorXd::Zero(n);
  A.K = Eigen::MatrixXd::Zero(n, n);
  A.C = Eigen::MatrixXd::Zero(n, n);
  const double l = p.sleeper_spacing;
  for (int i = 0; i < kSleepers; ++i) {
    A.m[A.rail + i] = 2.0 * p.rail_mass_per_m * l;
    A.m[A.sleeper + i] = p.sleeper_mass;
    A.m[A.ballast + i] = p.ballast_mass;
    if (e.subgrade) A.m[A.subgrade + i] = e.subgrade_mass;
  }
  // Both rails' bending: energy Σ EI/l³ · (Δ²w)²/2 over interior nodes (free rail ends).
  const double kb = 2.0 * p.rail_EI / (l * l * l);
  for (int i = 1; i + 1 < kSleepers; ++i) {
    const int idx[3] = {A.rail + i - 1, A.rail + i, A.rail + i + 1};
    const double d[3] = {1.0, -2.0, 1.0};
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) A.K(idx[r], idx[c]) += kb * d[r] * d[c];
  }
  for (int i = 0; i < kSleepers; ++i) {
    A.links.push_back({A.rail + i, A.sleeper + i, p.rail_pad_k, p.rail_pad_c});
    const bool gapped = e.hanging && i + 1 == e.hanging_sleeper;
    const double k_link = p.usp ? p.usp_k : p.contact_k;
    const double c_link = p.usp ? p.usp_c : p.contact_c;
    if (gapped) A.gap_link = static_cast<int>(A.links.size());
    A.links.push_back({A.sleeper + i, A.ballast + i, k_link, c_link});
    if (ve && !gapped) {
      double k1 = 0, c1 = 0;
      zener_branch(p.usp_k, e.usp_dynamic_ratio, e.usp_loss_factor, omega_main, &k1, &c1);
      A.links.push_back({A.sleeper + i, A.zener + i, k1, 0.0});
      A.links.push_back({A.zener + i, A.ballast + i, 0.0, c1});
    }
    if (e.subgrade) {
      A.links.push_back({A.ballast + i, A.subgrade + i, p.ballast_k, p.ballast_c});
      A.links.push_back({A.subgrade + i, -1, e.subgrade_k, e.subgrade_c});
    } else {
      A.links.push_back({A.ballast + i, -1, p.ballast_k, p.ballast_c});
    }
    if (i + 1 < kSleepers) A.links.push_back({A.ballast + i, A.ballast + i + 1, p.ballast_shear_k, p.ballast_shear_c});
  }
  for (int li = 0; li < static_cast<int>(A.links.size()); ++li)
    if (li != A.gap_link) add_link(A.K, A.C, A.links[li]);
  return A;
}

double main_omega(const loading::LoadingProgram& prog) {
  const auto* s = prog.main_stage();
  return 2.0 * std::numbers::pi * (s ? s->frequency_Hz : 2.0);
}

// Second-order base-excited sensor mount: H(s) = (2ζωs + ω²)/(s² + 2ζωs + ω²), bilinear transform
// prewarped at ω, applied in place.
void mount_filter(std::vector<double>& x, double dt, double f, double zeta) {
  const double w = 2.0 * std::numbers::pi * f;
  const double K = w / std::tan(w * dt / 2.0);
  const double a0 = K * K + 2 * zeta * w * K + w * w;
  const double b0 = (2 * zeta * w * K + w * w) / a0, b1 = (2 * w * w) / a0, b2 = (w * w - 2 * zeta * w * K) / a0;
  const double a1 = (2 * w * w - 2 * K * K) / a0, a2 = (K * K - 2 * zeta * w * K + w * w) / a0;
  double x1 = x.empty() ? 0 : x[0], x2 = x1, y1 = x1, y2 = x1;
  for (double& v : x) {
    const double y = b0 * v + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2;
    x2 = x1, x1 = v, y2 = y1, y1 = y;
    v = y;
  }
}

}  // namespace

void apply_sensor_effects(SimResult& r, const Extensions& e) {
  if (e.mount) mount_filter(r.channels["acc_s4"], r.dt, e.mount_f, e.mount_zeta);
  if (e.drift) {
    auto it = r.channels.find(e.drift_channel);
    if (it == r.channels.end()) throw std::invalid_argument("transducer_drift: no channel '" + e.drift_channel + "'");
    const double t0 = std::max(e.drift_t0, r.time.empty() ? 0.0 : r.time.front());
    for (std::size_t k = 0; k < it->second.size(); ++k) it->second[k] += e.drift_rate * std::max(0.0, r.time[k] - t0);
  }
}

json ModelParameters::to_json() const {
  return {{"sleeper_spacing_m", sleeper_spacing}, {"sleeper_mass_kg", sleeper_mass}, {"rail_mass_kg_per_m", rail_mass_per_m},
          {"rail_EI_Nm2", rail_EI}, {"rail_pad_k_N_per_m", rail_pad_k}, {"rail_pad_c_Ns_per_m", rail_pad_c},
          {"ballast_mass_kg", ballast_mass}, {"ballast_k_N_per_m", ballast_k}, {"ballast_c_Ns_per_m", ballast_c},
          {"ballast_shear_k_N_per_m", ballast_shear_k}, {"ballast_shear_c_Ns_per_m", ballast_shear_c}, {"usp", usp},
          {"usp_k_N_per_m", usp_k}, {"usp_c_Ns_per_m", usp_c}, {"contact_k_N_per_m", contact_k},
          {"contact_c_Ns_per_m", contact_c}, {"ripple_fraction", ripple_fraction}, {"ripple_cutoff_Hz", ripple_cutoff_Hz},
          {"settle_s1_m", settle_s1}, {"settle_N1", settle_N1}, {"settle_s2_m", settle_s2}, {"settle_N2", settle_N2},
          {"settle_P_ref_N", settle_P_ref}, {"settle_n", settle_n}, {"settle_envelope_Hz", settle_envelope_Hz}, {"ballast_point_fraction", ballast_point_fraction},
          {"dt_s", dt}};
}

ModelParameters ModelParameters::from_json(const json& j, const std::string& path) {
  ModelParameters p;
  if (!j.is_object()) throw std::invalid_argument(path + ": must be an object");
  json d = p.to_json();
  for (const auto& [k, v] : j.items()) {
    if (!d.contains(k)) throw std::invalid_argument(path + "." + k + ": unknown model parameter");
    if (d[k].is_boolean() ? !v.is_boolean() : !(v.is_number() && std::isfinite(v.get<double>())))
      throw std::invalid_argument(path + "." + k + ": must be " + (d[k].is_boolean() ? "true or false" : "a finite number"));
    if (!d[k].is_boolean() && !(v.get<double>() >= 0.0)) throw std::invalid_argument(path + "." + k + ": must not be negative");
    d[k] = v;
  }
  p.sleeper_spacing = d["sleeper_spacing_m"], p.sleeper_mass = d["sleeper_mass_kg"], p.rail_mass_per_m = d["rail_mass_kg_per_m"];
  p.rail_EI = d["rail_EI_Nm2"], p.rail_pad_k = d["rail_pad_k_N_per_m"], p.rail_pad_c = d["rail_pad_c_Ns_per_m"];
  p.ballast_mass = d["ballast_mass_kg"], p.ballast_k = d["ballast_k_N_per_m"], p.ballast_c = d["ballast_c_Ns_per_m"];
  p.ballast_shear_k = d["ballast_shear_k_N_per_m"], p.ballast_shear_c = d["ballast_shear_c_Ns_per_m"], p.usp = d["usp"];
  p.usp_k = d["usp_k_N_per_m"], p.usp_c = d["usp_c_Ns_per_m"], p.contact_k = d["contact_k_N_per_m"];
  p.contact_c = d["contact_c_Ns_per_m"], p.ripple_fraction = d["ripple_fraction"], p.ripple_cutoff_Hz = d["ripple_cutoff_Hz"];
  p.settle_s1 = d["settle_s1_m"], p.settle_N1 = d["settle_N1"], p.settle_s2 = d["settle_s2_m"], p.settle_N2 = d["settle_N2"];
  p.settle_P_ref = d["settle_P_ref_N"], p.settle_n = d["settle_n"], p.settle_envelope_Hz = d["settle_envelope_Hz"], p.ballast_point_fraction = d["ballast_point_fraction"];
  p.dt = d["dt_s"];
  for (double v : {p.sleeper_spacing, p.sleeper_mass, p.ballast_mass, p.ballast_k, p.dt, p.settle_P_ref, p.settle_N1, p.settle_N2})
    if (!(v > 0.0)) throw std::invalid_argument(path + ": masses, spacing, ballast stiffness, dt and settlement scales must be positive");
  if (p.dt > 2e-3) throw std::invalid_argument(path + ".dt_s: at most 2e-3 s (the accelerometer band needs it)");
  return p;
}

void apply_configuration(ModelParameters& p, const json& c) {
  if (!c.is_object()) return;
  if (c.contains("usp") && c["usp"].is_boolean()) p.usp = c["usp"].get<bool>();
  if (c.contains("usp_stiffness_kN_per_mm") && c["usp_stiffness_kN_per_mm"].is_number())
    p.usp_k = c["usp_stiffness_kN_per_mm"].get<double>() * 1e6;
  if (c.contains("sleeper_spacing_mm") && c["sleeper_spacing_mm"].is_number())
    p.sleeper_spacing = c["sleeper_spacing_mm"].get<double>() * 1e-3;
  if (!(p.usp_k > 0.0) || !(p.sleeper_spacing > 0.0)) throw std::invalid_argument("configuration: USP stiffness and sleeper spacing must be positive");
}

json Extensions::to_json() const {
  json j = json::object();
  if (subgrade) j["subgrade"] = {{"stiffness_MN_per_m", subgrade_k / 1e6}, {"damping_kNs_per_m", subgrade_c / 1e3}, {"mass_kg", subgrade_mass}};
  if (breakage) j["breakage"] = {{"rate_um_per_cycle", breakage_rate * 1e6}};
  if (usp_viscoelastic) j["usp_viscoelastic"] = {{"dynamic_ratio", usp_dynamic_ratio}, {"loss_factor", usp_loss_factor}};
  if (actuator) j["actuator_dynamics"] = {{"lag_ms", actuator_tau * 1e3}};
  if (mount) j["accelerometer_mount"] = {{"frequency_Hz", mount_f}, {"damping_ratio", mount_zeta}};
  if (drift) j["transducer_drift"] = {{"channel", drift_channel}, {"rate_um_per_s", drift_rate * 1e6}};
  if (hanging) j["hanging_sleeper"] = {{"sleeper", hanging_sleeper}, {"gap_mm", hanging_gap * 1e3}};
  if (calibration) {
    j["load_calibration"] = {{"gain", calibration_gain}};
    if (calibration_load_exponent > 0) j["load_calibration"]["load_exponent"] = calibration_load_exponent;
  }
  return j;
}

std::vector<double> natural_frequencies(const ModelParameters& p, const Extensions& e0) {
  Extensions e = e0;
  e.usp_viscoelastic = false;  // massless internal DOFs: frequencies of the elastic skeleton
  e.hanging = false;
  const Assembly A = assemble(p, e, 2.0 * std::numbers::pi * 2.0);
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(A.K, A.m.asDiagonal().toDenseMatrix());
  std::vector<double> f;
  for (int i = 0; i < A.n; ++i) f.push_back(std::sqrt(std::max(0.0, es.eigenvalues()[i])) / (2.0 * std::numbers::pi));
  return f;
}

SimResult simulate(const ModelParameters& p, const Extensions& e, const loading::LoadingProgram& prog, const SimOptions& o) {
  const Assembly A = assemble(p, e, main_omega(prog));
  const int n = A.n;
  const double dt = p.dt;
  const double t_end = o.t_end < 0.0 ? prog.duration() : o.t_end;
  if (!(t_end > o.t_start)) throw std::invalid_argument("simulate: the time window is empty");
  const auto steps = static_cast<std::int64_t>(std::ceil((t_end - o.t_start) / dt));
  if (steps > 50'000'000) throw std::invalid_argument("simulate: more than 5e7 steps");

  // Gap link: stiffness present only when closed; closed force k·(δ − g).
  Eigen::MatrixXd Kc = A.K, Cc = A.C;
  double gap = 0.0;
  Link gl{0, 0, 0, 0};
  if (A.gap_link >= 0) {
    gl = A.links[A.gap_link];
    gap = e.hanging_gap;
    add_link(Kc, Cc, gl);
  }
  Eigen::VectorXd fg = A.m * p.gravity;
  // Gap force offset vector when closed: the link pushes with −k·g·(e_a − e_b).
  Eigen::VectorXd gvec = Eigen::VectorXd::Zero(n);
  if (A.gap_link >= 0) gvec[gl.a] = gl.k * gap, gvec[gl.b] = -gl.k * gap;

  // Static equilibrium under gravity (gap: try open, then closed).
  Eigen::VectorXd u;
  bool closed = true;
  {
    // Massless Zener DOFs have stiffness only through k1 (their dashpot carries no static load).
    auto solve_static = [&](const Eigen::MatrixXd& K, const Eigen::VectorXd& f) { return Eigen::VectorXd(K.fullPivLu().solve(f)); };
    if (A.gap_link >= 0) {
      u = solve_static(A.K, fg);
      closed = (u[gl.a] - u[gl.b]) > gap;
      if (closed) u = solve_static(Kc, fg + gvec);
    } else {
      u = solve_static(A.K, fg);
    }
  }
  const Eigen::VectorXd u0 = u;
  Eigen::VectorXd v = Eigen::VectorXd::Zero(n), a = Eigen::VectorXd::Zero(n);

  const double beta = 0.25, gamma = 0.5;
  const double a0 = 1.0 / (beta * dt * dt), a1 = gamma / (beta * dt), a2 = 1.0 / (beta * dt), a3 = 1.0 / (2 * beta) - 1.0;
  const double a4 = gamma / beta - 1.0, a5 = dt / 2.0 * (gamma / beta - 2.0);
  const Eigen::MatrixXd Mdiag = A.m.asDiagonal();
  const Eigen::MatrixXd Ko = A.K + a0 * Mdiag + a1 * A.C;
  const Eigen::MatrixXd Kcl = Kc + a0 * Mdiag + a1 * Cc;
  const Eigen::MatrixXd inv_open = Ko.inverse();
  const Eigen::MatrixXd inv_closed = A.gap_link >= 0 ? Eigen::MatrixXd(Kcl.inverse()) : inv_open;

  // Hydraulics.
  const double alpha = std::exp(-2.0 * std::numbers::pi * p.ripple_cutoff_Hz * dt);
  const double ripple_scale = std::sqrt((1.0 + alpha) / (1.0 - alpha));
  std::mt19937_64 rng(o.ripple_seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::array<double, 3> hyd{0, 0, 0}, ripple{0, 0, 0};
  // The actuator's first-order lag, exact for a command linear over each step as the coupled
  // scene's load.lag solves it (solver/loading/actuator.h), so a fitted τ means the same in both.
  const double tau = e.actuator && e.actuator_tau > 0 ? e.actuator_tau : 0.0;
  const double lag = tau > 0 ? -std::expm1(-dt / tau) : 1.0;  // 1 − e^{−dt/τ}
  const double gain = e.calibration ? e.calibration_gain : 1.0;
  // Under a recalibrated load the settlement law takes the fitted exponent n in place of the
  // model's: the gain scales the settlement by gain^n. (Where the cycles' peak P differs from
  // P_ref the exponent also shapes the law at gain 1; applying n to the gain's share alone,
  // gain^(n − n_model), left the blind load_calibration case at a 5.8 % gain error in the fit's
  // 40 evaluations: docs/diagnosis.md.)
  const double settle_n = e.calibration && e.calibration_load_exponent > 0 ? e.calibration_load_exponent : p.settle_n;
  const auto* main = prog.main_stage();
  const double pa_per_N = main ? prog.pressure_for_force(main->amplitude_N) * 1e6 / main->amplitude_N : 0.0;
  hyd = prog.force(o.t_start);  // the hydraulics start settled on the command
  std::array<double, 3> cmd_prev = hyd;

  SimResult r;
  r.quantity = {{"F3", "force"}, {"F4", "force"}, {"F5", "force"}, {"P4", "oil_pressure"}, {"acc_s4", "acceleration"},
                {"acc_b4", "acceleration"}, {"set_s3", "settlement"}, {"set_s4", "settlement"}, {"set_s5", "settlement"},
                {"disp_b4", "ballast_displacement"}};
  for (const auto& [k, q] : r.quantity) r.channels[k].reserve(static_cast<std::size_t>(steps + 1));
  r.time.reserve(static_cast<std::size_t>(steps + 1));
  std::array<double, kSleepers> peak{};
  std::array<double, kSleepers> static_link{};
  auto link_force = [&](int i, const Eigen::VectorXd& uu, const Eigen::VectorXd& vv) {
    const int s = A.sleeper + i, b = A.ballast + i;
    double d = uu[s] - uu[b];
    const bool gapped = A.gap_link >= 0 && gl.a == s;
    const double k = p.usp ? p.usp_k : p.contact_k, c = p.usp ? p.usp_c : p.contact_c;
    if (gapped) {
      if (d <= gap) return 0.0;
      d -= gap;
    }
    double f = k * d + c * (vv[s] - vv[b]);
    if (A.zener >= 0 && !gapped) f += A.K(s, A.zener + i) * -(uu[s] - uu[A.zener + i]);
    return f;
  };
  for (int i = 0; i < kSleepers; ++i) static_link[i] = link_force(i, u, v);
  peak = static_link;
  std::array<double, kSleepers> smooth = static_link, cycle_peak = static_link, peak_sum{};
  std::array<int, kSleepers> peak_count{};
  double cycle_index = std::floor(prog.cycles_at(o.t_start));
  const double envelope = 1.0 - std::exp(-2.0 * std::numbers::pi * p.settle_envelope_Hz * dt);

  struct {
    std::array<std::vector<double>*, 3> force, set;
    std::vector<double>*p4, *acc_s4, *acc_b4, *disp_b4;
  } out{{&r.channels["F3"], &r.channels["F4"], &r.channels["F5"]},
        {&r.channels["set_s3"], &r.channels["set_s4"], &r.channels["set_s5"]},
        &r.channels["P4"], &r.channels["acc_s4"], &r.channels["acc_b4"], &r.channels["disp_b4"]};
  Eigen::VectorXd f(n), rhs(n), un(n);
  for (std::int64_t step = 0; step <= steps; ++step) {
    const double t = o.t_start + static_cast<double>(step) * dt;
    if (step > 0) {
      const std::array<double, 3> cmd = prog.force(t);
      const auto& st = prog.stage_at(std::max(t, 0.0));
      const bool loading_now = t >= 0.0 && t < prog.duration() && st.type != "rest";
      const double rms = loading_now ? p.ripple_fraction * st.amplitude_N : 0.0;
      for (int k = 0; k < 3; ++k) {
        hyd[k] = cmd[k] - (cmd[k] - cmd_prev[k]) / dt * tau * lag + (hyd[k] - cmd_prev[k]) * (1.0 - lag);
        cmd_prev[k] = cmd[k];
        ripple[k] = alpha * ripple[k] + (1.0 - alpha) * ripple_scale * rms * normal(rng);
      }
      f = fg;
      for (int k = 0; k < 3; ++k) f[A.sleeper + 2 + k] += gain * (hyd[k] + ripple[k]);
      rhs = f + A.m.cwiseProduct(a0 * u + a2 * v + a3 * a);
      const Eigen::VectorXd cv = a1 * u + a4 * v + a5 * a;
      // Damping term depends on the contact state; gap offset too.
      bool state = closed;
      for (int it = 0; it < 4; ++it) {
        Eigen::VectorXd rr = rhs + (state ? Cc : A.C) * cv;
        if (state && A.gap_link >= 0) rr += gvec;
        un = (state ? inv_closed : inv_open) * rr;
        if (A.gap_link < 0) break;
        const bool now = (un[gl.a] - un[gl.b]) > gap;
        if (now == state) break;
        state = now;
      }
      closed = state;
      const Eigen::VectorXd an = a0 * (un - u) - a2 * v - a3 * a;
      v += dt * ((1.0 - gamma) * a + gamma * an);
      a = an;
      u = un;
    }
    const double N = prog.cycles_at(t);
    r.time.push_back(t);
    std::array<double, kSleepers> S{};
    const bool new_cycle = std::floor(N) > cycle_index;
    if (new_cycle) cycle_index = std::floor(N);
    for (int i = 0; i < kSleepers; ++i) {
      // The densification responds to the load amplitude, not to the servo ripple: the peak of
      // the low-passed link force in each load cycle, averaged over the cycles completed so far.
      smooth[i] += (link_force(i, u, v) - smooth[i]) * envelope;
      if (new_cycle) {
        peak_sum[i] += cycle_peak[i], ++peak_count[i];
        cycle_peak[i] = smooth[i];
      }
      cycle_peak[i] = std::max(cycle_peak[i], smooth[i]);
      peak[i] = std::max(peak[i], smooth[i]);
      const double P = peak_count[i] > 0 ? peak_sum[i] / peak_count[i] : cycle_peak[i];
      const double load = std::pow(std::max(P, 0.0) / p.settle_P_ref, settle_n);
      S[i] = load * (p.settle_s1 * (1.0 - std::exp(-N / p.settle_N1)) + p.settle_s2 * std::log1p(N / p.settle_N2));
      if (e.breakage) S[i] += load * e.breakage_rate * N;
    }
    for (int k = 0; k < 3; ++k) out.force[k]->push_back(gain * (hyd[k] + ripple[k]));
    out.p4->push_back(pa_per_N * (hyd[1] + ripple[1]));
    out.acc_s4->push_back(-a[A.sleeper + 3]);
    out.acc_b4->push_back(-a[A.ballast + 3]);
    for (int k = 0; k < 3; ++k) out.set[k]->push_back(u[A.sleeper + 2 + k] - u0[A.sleeper + 2 + k] + S[2 + k]);
    out.disp_b4->push_back(u[A.ballast + 3] - u0[A.ballast + 3] + p.ballast_point_fraction * S[3]);
  }
  r.dt = dt;
  apply_sensor_effects(r, e);
  for (int i = 0; i < kSleepers; ++i) r.peak_link_force[i] = peak[i];
  return r;
}

}  // namespace bedtwin::analysis
