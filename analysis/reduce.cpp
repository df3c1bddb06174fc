#include "analysis/reduce.h"

#include <nlopt.hpp>

#include <cmath>
#include <numbers>

#include "analysis/compare.h"
#include "analysis/diagnose.h"
#include "analysis/signal.h"
#include "solver/loading/loading.h"

namespace bedtwin::analysis {
namespace {

struct Param {
  const char* name;
  double ModelParameters::*field;
  double lo, hi;
};

const std::vector<Param>& fitted() {
  static const std::vector<Param> p = {
      {"ballast_k_N_per_m", &ModelParameters::ballast_k, 1e6, 1e10},
      {"ballast_c_Ns_per_m", &ModelParameters::ballast_c, 1e2, 1e6},
      {"ballast_mass_kg", &ModelParameters::ballast_mass, 5.0, 5000.0},
      {"sleeper_mass_kg", &ModelParameters::sleeper_mass, 100.0, 800.0},
      {"ripple_fraction", &ModelParameters::ripple_fraction, 1e-5, 0.1},
      {"settle_s1_m", &ModelParameters::settle_s1, 1e-7, 5e-2},
      {"settle_N1", &ModelParameters::settle_N1, 0.05, 50.0},
      {"settle_s2_m", &ModelParameters::settle_s2, 1e-8, 1e-2},
  };
  return p;
}

double to_u(const Param& p, double v) { return std::log(std::clamp(v, p.lo, p.hi) / p.lo) / std::log(p.hi / p.lo); }
double from_u(const Param& p, double u) { return p.lo * std::pow(p.hi / p.lo, std::clamp(u, 0.0, 1.0)); }

}  // namespace

ModelParameters read_model_file(const json& j) {
  return ModelParameters::from_json(j.contains("model") ? j["model"] : j, "model");
}

json ReduceResult::to_json() const {
  json before = json::object(), after = json::object();
  for (const auto& [k, v] : nrmse_before) before[k] = v;
  for (const auto& [k, v] : nrmse_after) after[k] = v;
  json fitted_names = json::array();
  for (const auto& p : fitted()) fitted_names.push_back(p.name);
  return {{"model", model.to_json()},
          {"fit",
           {{"single_sleeper", single_sleeper}, {"fitted", fitted_names}, {"nrmse_start", before}, {"nrmse_identified", after},
            {"cost_start", J_before}, {"cost_identified", J_after}, {"evaluations", evaluations}}}};
}

ReduceResult identify_reduced_model(const BenchLog& log, const json& program, const ModelParameters& start, const ReduceOptions& o) {
  const LogSetup setup = setup_for_log(log, program, start);
  const loading::LoadingProgram& prog = setup.program;
  ModelParameters p = setup.model;
  ReduceResult res;
  res.single_sleeper = !log.channel("F3") && !log.channel("F5") && !log.channel("set_s3") && !log.channel("set_s5");
  if (res.single_sleeper) {
    p.rail_EI = 0, p.ballast_shear_k = 0, p.ballast_shear_c = 0;
    p.rail_mass_per_m = 0, p.rail_pad_k = 1e11, p.rail_pad_c = 0;
  }
  const Comparator cmp(log, prog);
  const SimOptions so{cmp.sim_start(), cmp.sim_end(), o.ripple_seed};
  auto cost = [&](const ModelParameters& m, Comparator::Score* out = nullptr) {
    try {
      const Comparator::Score s = cmp.score(simulate(m, {}, prog, so));
      if (out) *out = s;
      return 0.5 * (s.J_train + s.J_held);
    } catch (const std::exception&) {
      return 1e6;
    }
  };
  // Initial guess from the data: the first harmonic of settlement over force is the static
  // compliance 1/k_link + 1/k_ballast; the final settlement sets s1.
  const Channel* set4 = log.channel("set_s4");
  const Channel* f4 = log.channel("F4");
  const auto* main = prog.main_stage();
  if (set4 && f4 && main) {
    std::vector<double> t, xs, tf, xf;
    const double shift = cmp.coarse_shift();
    for (std::size_t i = 0; i < log.time.size(); ++i) {
      const double tp = log.time[i] + shift;
      if (tp < main->start_s + 1.0 / main->frequency_Hz || tp > main->start_s + main->duration_s) continue;
      if (std::isfinite(set4->values[i])) t.push_back(tp), xs.push_back(set4->values[i]);
      if (std::isfinite(f4->values[i])) tf.push_back(tp), xf.push_back(f4->values[i]);
    }
    if (t.size() > 40 && tf.size() > 40) {
      const double a_s = fit_harmonics(t, xs, main->frequency_Hz, 1, 3).amplitude[0];
      const double a_f = fit_harmonics(tf, xf, main->frequency_Hz, 1, 0).amplitude[0];
      const double k_link = p.usp ? p.usp_k : p.contact_k;
      const double c = a_s / a_f - 1.0 / k_link;
      if (c > 0) p.ballast_k = 1.0 / c;
      const double s_end = xs.back();
      if (s_end > 0) p.settle_s1 = 0.8 * s_end, p.settle_s2 = 0.05 * s_end;
    }
  }
  // P_ref: the run's own link-force amplitude under sleeper 4.
  p.settle_P_ref = std::max(1.0, simulate(p, {}, prog, so).peak_link_force[3]);
  Comparator::Score s0;
  res.J_before = cost(p, &s0);
  res.nrmse_before = s0.held;
  if (o.progress) o.progress("start: cost " + std::to_string(res.J_before));
  std::vector<double> u;
  for (const auto& q : fitted()) u.push_back(to_u(q, p.*(q.field)));
  struct Data {
    ModelParameters base;
    decltype(cost)* f;
    int evals;
  } data{p, &cost, 0};
  nlopt::opt opt(nlopt::LN_BOBYQA, static_cast<unsigned>(u.size()));
  opt.set_lower_bounds(std::vector<double>(u.size(), 0.0));
  opt.set_upper_bounds(std::vector<double>(u.size(), 1.0));
  opt.set_maxeval(o.max_evaluations);
  opt.set_initial_step(0.08);
  opt.set_xtol_abs(1e-4);
  opt.set_min_objective(
      [](const std::vector<double>& x, std::vector<double>&, void* d) {
        auto* dd = static_cast<Data*>(d);
        ModelParameters m = dd->base;
        for (std::size_t i = 0; i < x.size(); ++i) m.*(fitted()[i].field) = from_u(fitted()[i], x[i]);
        ++dd->evals;
        return (*dd->f)(m);
      },
      &data);
  double f = res.J_before;
  try {
    opt.optimize(u, f);
  } catch (const std::exception&) {
    // a stop by max evaluations or roundoff keeps the point reached
  }
  for (std::size_t i = 0; i < u.size(); ++i) p.*(fitted()[i].field) = from_u(fitted()[i], u[i]);
  Comparator::Score s1;
  res.J_after = cost(p, &s1);
  res.nrmse_after = s1.held;
  res.evaluations = data.evals;
  res.model = p;
  if (o.progress) o.progress("identified: cost " + std::to_string(res.J_after) + " after " + std::to_string(data.evals) + " evaluations");
  return res;
}

}  // namespace bedtwin::analysis
