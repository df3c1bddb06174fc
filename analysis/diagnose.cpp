#include "analysis/diagnose.h"

#include <nlopt.hpp>

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <set>
#include <sstream>

#include "analysis/causes.h"
#include "solver/loading/loading.h"

namespace bedtwin::analysis {
namespace {

double to_value(const CauseParameter& p, double u) {
  return p.log_scale ? p.lo * std::pow(p.hi / p.lo, u) : p.lo + u * (p.hi - p.lo);
}
double dvalue_du(const CauseParameter& p, double u) {
  return p.log_scale ? to_value(p, u) * std::log(p.hi / p.lo) : p.hi - p.lo;
}

std::string fmt_num(double v, int digits = 3) {
  std::ostringstream s;
  s.precision(digits);
  s << v;
  return s.str();
}

struct Context {
  const Comparator* cmp;
  const loading::LoadingProgram* prog;
  ModelParameters p;
  SimOptions so;
  double n_eff_train = 1, n_eff_held = 1;
  // Per channel, the NRMSE its noise alone gives (the level a discrepancy must exceed).
  std::map<std::string, double> noise_level;
  // The fit's cost: the geometric mean over channels of NRMSE² + level². Its log is −2/n times
  // the likelihood with one residual variance per channel, bounded below by the channel's
  // noise: every channel's relative improvement counts alike whatever its scale (the arithmetic
  // mean of NRMSE² lets a channel with a large residual outvote one with a small sharp one),
  // and a channel already within its noise adds nothing.
  // A channel the run could not score (not finite) counts as NRMSE 1e3.
  double G(const std::map<std::string, double>& nrmse) const {
    double l = 0;
    for (const auto& [ch, f] : noise_level) {
      const auto it = nrmse.find(ch);
      const double v = it == nrmse.end() ? 1e3 : it->second;
      l += std::log(std::max(v * v + f * f, 1e-300));
    }
    return noise_level.empty() ? 1.0 : std::exp(l / static_cast<double>(noise_level.size()));
  }
  double aic(double G, std::size_t k) const { return n_eff_held * std::log(std::max(G, 1e-300)) + 2.0 * static_cast<double>(k); }
};

Extensions without_sensors(Extensions e) {
  e.mount = false, e.drift = false;
  return e;
}

// Fits one cause (all its variants) on top of `base`.
CauseFit fit_cause(const Context& ctx, const Cause& c, const Extensions& base, const SimResult& base_dyn,
                   std::size_t base_params, const DiagnoseOptions& o) {
  const std::size_t np = c.parameters.size();
  int evals = 0;
  auto build = [&](const std::vector<double>& u, const std::string& variant) {
    Extensions e = base;
    std::vector<double> x(np);
    for (std::size_t i = 0; i < np; ++i) x[i] = to_value(c.parameters[i], std::clamp(u[i], 0.0, 1.0));
    c.apply(e, x, variant);
    e.drift_t0 = ctx.cmp->log_start();
    return e;
  };
  auto run = [&](const Extensions& e) {
    ++evals;
    if (c.sensor_only) {
      SimResult s = base_dyn;
      apply_sensor_effects(s, e);
      return s;
    }
    return simulate(ctx.p, e, *ctx.prog, ctx.so);
  };
  auto J_train = [&](const std::vector<double>& u, const std::string& variant) {
    try {
      return ctx.G(ctx.cmp->score(run(build(u, variant))).train);
    } catch (const std::exception&) {
      return 1e6;
    }
  };
  // Coarse grid over every variant.
  struct Start {
    double J;
    std::vector<double> u;
    std::string variant;
  };
  std::vector<Start> starts;
  const std::vector<std::string> variants = c.variants.empty() ? std::vector<std::string>{""} : c.variants;
  const int g = std::max(2, o.grid_points);
  std::size_t total = 1;
  for (std::size_t i = 0; i < np; ++i) total *= static_cast<std::size_t>(g);
  for (const auto& v : variants)
    for (std::size_t k = 0; k < total; ++k) {
      std::vector<double> u(np);
      std::size_t r = k;
      for (std::size_t i = 0; i < np; ++i) {
        u[i] = (static_cast<double>(r % static_cast<std::size_t>(g)) + 0.5) / g;
        r /= static_cast<std::size_t>(g);
      }
      starts.push_back({J_train(u, v), u, v});
    }
  std::sort(starts.begin(), starts.end(), [](const Start& a, const Start& b) { return a.J < b.J; });
  // Local searches from the best grid points, and from the best point of every variant (at zero
  // effect all variants tie, so the overall best few may all be the wrong one).
  std::vector<Start> chosen;
  for (const auto& st : starts)
    if (static_cast<int>(chosen.size()) < o.local_starts) chosen.push_back(st);
  for (const auto& v : variants) {
    bool have = false;
    for (const auto& c2 : chosen) have |= c2.variant == v;
    if (have) continue;
    for (const auto& st : starts)
      if (st.variant == v) {
        chosen.push_back(st);
        break;
      }
  }
  Start best = starts.front();
  for (Start st : chosen) {
    nlopt::opt opt(np >= 2 ? nlopt::LN_BOBYQA : nlopt::LN_COBYLA, static_cast<unsigned>(np));
    opt.set_lower_bounds(std::vector<double>(np, 0.0));
    opt.set_upper_bounds(std::vector<double>(np, 1.0));
    opt.set_maxeval(o.local_evaluations);
    opt.set_xtol_abs(1e-4);
    opt.set_initial_step(0.5 / g);
    struct Data {
      decltype(J_train)* f;
      const std::string* variant;
    } data{&J_train, &st.variant};
    opt.set_min_objective(
        [](const std::vector<double>& u, std::vector<double>&, void* d) {
          auto* dd = static_cast<Data*>(d);
          return (*dd->f)(u, *dd->variant);
        },
        &data);
    std::vector<double> u = st.u;
    double f = st.J;
    try {
      opt.optimize(u, f);
    } catch (const std::exception&) {
      f = J_train(u, st.variant);  // roundoff or max-eval stops: keep the point reached
    }
    if (f < best.J) best = {f, u, st.variant};
  }
  CauseFit fit;
  fit.name = c.name, fit.variant = best.variant;
  for (const auto& cp : c.parameters) fit.parameter_names.push_back(cp.name), fit.units.push_back(cp.unit);
  for (std::size_t i = 0; i < np; ++i) {
    fit.values.push_back(to_value(c.parameters[i], best.u[i]));
    fit.at_bound.push_back(best.u[i] <= 1e-3 ? -1 : best.u[i] >= 1.0 - 1e-3 ? 1 : 0);  // within 0.1 % of the range
  }
  // Uncertainty: Laplace approximation of the training likelihood (n_eff/2)·log G, cov = 2G/n_eff · H⁻¹ (in u).
  {
    const double h = 0.01;
    Eigen::MatrixXd H(static_cast<Eigen::Index>(np), static_cast<Eigen::Index>(np));
    auto Ju = [&](std::vector<double> u) { return J_train(u, best.variant); };
    auto shifted = [&](std::size_t i, double di, std::size_t j, double dj) {
      std::vector<double> u = best.u;
      u[i] = std::clamp(u[i] + di, 0.0, 1.0);
      u[j] = std::clamp(u[j] + dj, 0.0, 1.0);
      return u;
    };
    const double J0 = Ju(best.u);
    for (std::size_t i = 0; i < np; ++i)
      for (std::size_t j = i; j < np; ++j) {
        double v;
        if (i == j) v = (Ju(shifted(i, h, i, 0)) - 2 * J0 + Ju(shifted(i, -h, i, 0))) / (h * h);
        else
          v = (Ju(shifted(i, h, j, h)) - Ju(shifted(i, h, j, -h)) - Ju(shifted(i, -h, j, h)) + Ju(shifted(i, -h, j, -h))) / (4 * h * h);
        H(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = H(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(i)) = v;
      }
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(H);
    const bool pd = es.eigenvalues().minCoeff() > 0;
    const Eigen::MatrixXd cov = pd ? Eigen::MatrixXd(2.0 * J0 / ctx.n_eff_train * H.inverse()) : Eigen::MatrixXd();
    for (std::size_t i = 0; i < np; ++i)
      fit.uncertainty.push_back(pd ? std::sqrt(cov(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(i))) *
                                         std::abs(dvalue_du(c.parameters[i], best.u[i]))
                                   : std::numeric_limits<double>::quiet_NaN());
  }
  const Comparator::Score sc = ctx.cmp->score(run(build(best.u, best.variant)));
  fit.J_train = sc.J_train, fit.J_held = sc.J_held, fit.held_nrmse = sc.held;
  fit.G_train = ctx.G(sc.train), fit.G_held = ctx.G(sc.held);
  fit.aic = ctx.aic(fit.G_held, base_params + np);
  fit.evaluations = evals;
  return fit;
}

json nrmse_json(const std::map<std::string, double>& m) {
  json j = json::object();
  for (const auto& [k, v] : m) j[k] = v;
  return j;
}

double overall(double J) { return std::sqrt(J); }

}  // namespace

json CauseFit::parameters_json() const {
  json p = json::object(), u = json::object(), b = json::object();
  for (std::size_t i = 0; i < values.size(); ++i) {
    const std::string key = parameter_names[i] + (units[i].empty() ? "" : "_" + units[i]);
    p[key] = values[i];
    u[key] = std::isfinite(uncertainty[i]) ? json(uncertainty[i]) : json(nullptr);
    if (i < at_bound.size() && at_bound[i] != 0) b[key] = at_bound[i] < 0 ? "lower" : "upper";
  }
  if (!variant.empty()) p[name == "hanging_sleeper" ? "sleeper" : "channel"] = name == "hanging_sleeper" ? json(std::stoi(variant)) : json(variant);
  return {{"parameters", p}, {"uncertainty", u}, {"at_bound", b}};
}

int max_fits(const ModelParameters& p, const DiagnoseOptions& o) {
  int n = 0;
  for (const auto& c : cause_library()) n += c.applicable(p) ? 1 : 0;
  int total = 0;
  for (int r = 0; r < std::max(1, o.max_causes); ++r) total += std::max(0, n - r);
  return total;
}

json resolve_program(const BenchLog& log, const json& program) {
  json p = program;
  if (p.is_null() || p.empty()) {
    if (!log.metadata.contains("program"))
      throw std::invalid_argument("log.json has no 'program' and none was given: pass the loading program the bench ran (--program)");
    p = log.metadata["program"];
  }
  if (!p.is_object() || !p.contains("loading"))
    throw std::invalid_argument("program: a bench program needs a 'loading' object (docs/loading.md)");
  return p;
}

LogSetup setup_for_log(const BenchLog& log, const json& program, const ModelParameters& model) {
  const json pj = resolve_program(log, program);
  LogSetup s{loading::parse_loading(pj["loading"], "program.loading"), model};
  if (log.metadata.contains("configuration")) apply_configuration(s.model, log.metadata["configuration"]);
  return s;
}

json compare_log(const BenchLog& log, const json& program, const ModelParameters& model, const CompareOptions& co) {
  const auto [prog, p] = setup_for_log(log, program, model);
  const Comparator cmp(log, prog, co);
  const SimResult sim = simulate(p, {}, prog, {cmp.sim_start(), cmp.sim_end(), 7});
  const auto sc = cmp.score(sim);
  const Comparator::Window all{cmp.train().t0, cmp.held_out().t1};
  return {{"log", log.name},
          {"aligned_on", cmp.aligned_on()},
          {"shift_s", sc.shift},
          {"window_s", {all.t0, all.t1}},
          {"overall_nrmse", overall(0.5 * (sc.J_train + sc.J_held))},
          {"noise_floor", nrmse_json(cmp.noise_floor(all))},
          {"channels", cmp.metrics(sim, sc.shift, all)}};
}

Extensions Diagnosis::extension_of(const CauseFit& fit) const {
  Extensions e;
  if (const Cause* c = find_cause(fit.name)) c->apply(e, fit.values, fit.variant);
  e.drift_t0 = extensions.drift_t0;  // the log's start, as every extension of this diagnosis has it
  return e;
}

json Diagnosis::to_json() const {
  json causes = json::array();
  for (const auto& c : chosen) {
    json e = c.parameters_json();
    json ev = json::array();
    for (const auto& [ch, before] : base_held) {
      const auto it = c.held_nrmse.find(ch);
      if (it == c.held_nrmse.end()) continue;
      ev.push_back({{"channel", ch}, {"heldout_nrmse_base", before}, {"heldout_nrmse_with_cause", it->second},
                    {"change", before > 0 ? it->second / before - 1.0 : 0.0}});
    }
    std::sort(ev.begin(), ev.end(), [](const json& a, const json& b) { return a["change"].get<double>() < b["change"].get<double>(); });
    const Cause* cd = find_cause(c.name);
    causes.push_back({{"name", c.name}, {"title", cd ? cd->title : c.name}, {"parameters", e["parameters"]},
                      {"uncertainty", e["uncertainty"]}, {"at_bound", e["at_bound"]}, {"delta_aic", c.delta_aic},
                      {"evidence", {{"signature", cd ? cd->signature : ""}, {"channels", ev}}}});
  }
  json cands = json::array();
  for (const auto& c : ranked) {
    json e = c.parameters_json();
    json held = json::object();  // per channel (the base model's: gain.channels)
    for (const auto& [ch, v] : c.held_nrmse) held[ch] = v;
    cands.push_back({{"name", c.name}, {"parameters", e["parameters"]}, {"uncertainty", e["uncertainty"]}, {"at_bound", e["at_bound"]}, {"train_cost", c.J_train}, {"train_G", c.G_train}, {"heldout_G", c.G_held},
                     {"heldout_cost", c.J_held}, {"heldout_nrmse", held}, {"aic", c.aic}, {"delta_aic", c.delta_aic}, {"evaluations", c.evaluations}});
  }
  json per = json::object();
  for (const auto& [ch, b] : base_held) {
    const double a = final_held.count(ch) ? final_held.at(ch) : b;
    per[ch] = {{"heldout_nrmse_before", b}, {"heldout_nrmse_after", a}, {"reduction", b > 0 ? 1.0 - a / b : 0.0}};
  }
  const double before = overall(base_J_held), after = overall(final_J_held);
  json j{{"verdict", verdict},
         {"summary", summary},
         {"causes", causes},
         {"candidates", cands},
         {"gain", {{"heldout_nrmse_before", before}, {"heldout_nrmse_after", after}, {"reduction", before > 0 ? 1.0 - after / before : 0.0},
                   {"channels", per}}},
         {"noise_floor", nrmse_json(noise_floor)},
         {"extension", extensions.to_json()},
         {"alignment_shift_s", shift},
         {"effective_samples", n_eff},
         {"wall_s", wall_s}};
  if (!separating_measurement.empty()) j["separating_measurement"] = separating_measurement;
  return j;
}

Diagnosis diagnose(const BenchLog& log, const json& program, const DiagnoseOptions& o) {
  const auto t_begin = std::chrono::steady_clock::now();
  auto say = [&](const std::string& s) {
    static std::mutex m;
    std::lock_guard lock(m);
    if (o.progress) o.progress(s);
  };
  const LogSetup setup = setup_for_log(log, program, o.model);
  const loading::LoadingProgram& prog = setup.program;
  Context ctx;
  ctx.p = setup.model;
  const Comparator cmp(log, prog, o.compare);
  ctx.cmp = &cmp, ctx.prog = &prog;
  ctx.so = {cmp.sim_start(), cmp.sim_end(), o.ripple_seed};
  const std::size_t nch = cmp.channels().size();
  const double f0 = std::max(cmp.main_frequency(), 0.1);
  ctx.n_eff_train = 2.0 * f0 * (cmp.train().t1 - cmp.train().t0) * static_cast<double>(nch);
  ctx.n_eff_held = 2.0 * f0 * (cmp.held_out().t1 - cmp.held_out().t0) * static_cast<double>(nch);

  Diagnosis d;
  d.n_eff = ctx.n_eff_held;
  say("aligned on " + cmp.aligned_on() + ": program time = log time + " + fmt_num(cmp.coarse_shift(), 4) + " s");
  const SimResult base_sim = simulate(ctx.p, {}, prog, ctx.so);
  const auto base = cmp.score(base_sim);
  d.shift = base.shift;
  d.base_held = base.held, d.base_J_held = base.J_held;
  d.noise_floor = cmp.noise_floor(cmp.held_out());
  {  // the acceleration spectrum's floor: two realisations of the model's own ripple
    SimOptions so2 = ctx.so;
    so2.ripple_seed = o.ripple_seed + 1000;
    const SimResult other = simulate(ctx.p, {}, prog, so2);
    for (const auto& m : cmp.channels())
      if (m.spectral) {
        const json a = cmp.bands(base_sim, base.shift, m.name, cmp.held_out()), b = cmp.bands(other, base.shift, m.name, cmp.held_out());
        double num = 0, den = 0;
        for (std::size_t k = 0; k < a["simulated_rms"].size(); ++k) {
          const double x = a["simulated_rms"][k], y = b["simulated_rms"][k];
          num += (x - y) * (x - y), den += y * y;
        }
        d.noise_floor[m.name] = den > 0 ? std::sqrt(num / den) : 0.0;
      }
  }
  // A discrepancy exists only where some channel's residual stands above its noise: for a
  // deterministic channel 3× its sensor-noise NRMSE + 0.02, for a spectral one (whose floor is
  // itself the spread between two realisations of the excitation) 2× that floor + 0.05.
  std::set<std::string> spectral;
  for (const auto& m : cmp.channels())
    if (m.spectral) spectral.insert(m.name);
  for (const auto& m : cmp.channels()) {
    const double floor = d.noise_floor.count(m.name) ? d.noise_floor.at(m.name) : 0.0;
    ctx.noise_level[m.name] = m.spectral ? 2.0 * floor + 0.05 : 3.0 * floor + 0.02;
  }
  auto above_noise = [&](const std::map<std::string, double>& held) {
    std::vector<std::string> above;
    for (const auto& [ch, v] : held) {
      const auto it = ctx.noise_level.find(ch);
      if (v > (it == ctx.noise_level.end() ? 0.02 : it->second)) above.push_back(ch);
    }
    return above;
  };
  d.base_G_held = ctx.G(base.held);
  const double aic_base = ctx.aic(d.base_G_held, 0);
  say("base model: held-out NRMSE " + fmt_num(overall(base.J_held)));

  int fits_done = 0;
  const int fits_total = max_fits(ctx.p, o);
  auto screen = [&](const Extensions& on_top, std::size_t base_params, const std::vector<std::string>& skip, double aic_ref) {
    std::vector<const Cause*> todo;
    for (const auto& c : cause_library())
      if (c.applicable(ctx.p) && std::find(skip.begin(), skip.end(), c.name) == skip.end()) todo.push_back(&c);
    const SimResult dyn = simulate(ctx.p, without_sensors(on_top), prog, ctx.so);
    std::vector<CauseFit> fits(todo.size());
#pragma omp parallel for schedule(dynamic, 1)
    for (int i = 0; i < static_cast<int>(todo.size()); ++i) {
      fits[static_cast<std::size_t>(i)] = fit_cause(ctx, *todo[static_cast<std::size_t>(i)], on_top, dyn, base_params, o);
      say("  " + todo[static_cast<std::size_t>(i)]->name + ": held-out NRMSE " + fmt_num(overall(fits[static_cast<std::size_t>(i)].J_held)));
#pragma omp critical(bedtwin_diagnose_progress)
      {
        ++fits_done;
        if (o.on_fit) o.on_fit(fits_done, fits_total);
      }
    }
    for (auto& f : fits) f.delta_aic = aic_ref - f.aic;
    std::sort(fits.begin(), fits.end(), [](const CauseFit& a, const CauseFit& b) { return a.aic < b.aic; });
    return fits;
  };
  d.ranked = screen({}, 0, {}, aic_base);
  d.final_held = d.base_held, d.final_J_held = d.base_J_held;
  auto extension_of = [&](const std::vector<CauseFit>& fits) {
    Extensions e;
    for (const auto& f : fits) find_cause(f.name)->apply(e, f.values, f.variant);
    e.drift_t0 = cmp.log_start();
    return e;
  };
  const CauseFit& best = d.ranked.front();
  if (best.delta_aic > o.significance && !above_noise(d.base_held).empty()) {
    const CauseFit* rival = nullptr;
    for (const auto& f : d.ranked)
      if (f.name != best.name) {
        rival = &f;
        break;
      }
    if (rival && rival->delta_aic > o.significance && rival->aic - best.aic < o.ambiguity) {
      d.verdict = "ambiguous";
      d.chosen = {best, *rival};
      d.separating_measurement = separating_measurement(best.name, rival->name);
    } else {
      d.verdict = "cause";
      d.chosen = {best};
      std::size_t params = best.values.size();
      for (int round = 1; round < o.max_causes; ++round) {
        if (above_noise(d.chosen.back().held_nrmse).empty()) break;  // nothing left above noise
        say("screening a further cause on top of " + d.chosen.back().name);
        std::vector<std::string> skip;
        for (const auto& c : d.chosen) skip.push_back(c.name);
        auto more = screen(extension_of(d.chosen), params, skip, d.chosen.back().aic);
        if (more.empty() || more.front().delta_aic <= o.significance) break;
        d.chosen.push_back(more.front());
        params += more.front().values.size();
      }
    }
  } else {
    const std::vector<std::string> above = above_noise(d.base_held);
    d.verdict = above.empty() ? "none" : "unexplained";
    if (!above.empty()) {
      const json m = cmp.metrics(base_sim, base.shift, cmp.held_out());
      std::string where;
      for (const auto& ch : above) {
        where += (where.empty() ? "" : "; ") + ch + " (NRMSE " + fmt_num(d.base_held.at(ch), 2);
        if (m.contains(ch) && m[ch].contains("residual_spectrum"))
          where += ", residual peak at " + fmt_num(m[ch]["residual_spectrum"]["peak_Hz"].get<double>(), 3) + " Hz";
        where += ")";
      }
      d.summary = "unexplained: the residual is in " + where + "; no cause of the library explains it (best: " + best.name +
                  ", ΔAIC " + fmt_num(best.delta_aic, 3) + ")";
    }
  }
  // Extend and measure the gain.
  if (!d.chosen.empty()) {
    d.extensions = d.verdict == "ambiguous" ? extension_of({d.chosen.front()}) : extension_of(d.chosen);
    const SimResult after = simulate(ctx.p, d.extensions, prog, ctx.so);
    const auto sc = cmp.score(after);
    d.final_held = sc.held, d.final_J_held = sc.J_held;
    d.comparison_after = cmp.metrics(after, sc.shift, cmp.held_out());
  }
  d.comparison_before = cmp.metrics(base_sim, base.shift, cmp.held_out());
  const double before = overall(d.base_J_held), after = overall(d.final_J_held);
  if (d.verdict == "cause" || d.verdict == "ambiguous") {
    std::string names;
    for (std::size_t i = 0; i < d.chosen.size(); ++i) {
      const auto& c = d.chosen[i];
      names += (i ? (d.verdict == "ambiguous" ? " or " : " and ") : "") + find_cause(c.name)->title + " (";
      for (std::size_t k = 0; k < c.values.size(); ++k)
        names += (k ? ", " : "") + c.parameter_names[k] + " " + fmt_num(c.values[k]) +
                 (std::isfinite(c.uncertainty[k]) ? " ± " + fmt_num(c.uncertainty[k], 2) : "") + (c.units[k].empty() ? "" : " " + c.units[k]) +
                 (k < c.at_bound.size() && c.at_bound[k] != 0 ? (c.at_bound[k] > 0 ? " at the top of its range" : " at the bottom of its range") : "");
      if (!c.variant.empty()) names += std::string(", ") + (c.name == "hanging_sleeper" ? "sleeper " : "channel ") + c.variant;
      names += ")";
    }
    d.summary = (d.verdict == "ambiguous" ? "ambiguous: " : "cause: ") + names + "; held-out NRMSE " + fmt_num(before) + " → " +
                fmt_num(after) + " (" + fmt_num(100.0 * std::abs(1.0 - after / before), 3) + (after <= before ? " % lower)" : " % higher)");
    if (d.verdict == "ambiguous") d.summary += "; to tell them apart: " + d.separating_measurement;
  } else if (d.verdict == "none") {
    d.summary = "no significant discrepancy: held-out NRMSE " + fmt_num(before) + ", every channel within its noise; no cause improves it (best: " +
                best.name + ", ΔAIC " + fmt_num(best.delta_aic, 3) + ")";
  }
  d.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_begin).count();
  return d;
}

}  // namespace bedtwin::analysis
