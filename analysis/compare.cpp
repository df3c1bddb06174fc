#include "analysis/compare.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "analysis/signal.h"

namespace bedtwin::analysis {
namespace {

double median_rate(const std::vector<double>& t) {
  if (t.size() < 2) return 0.0;
  std::vector<double> d;
  d.reserve(t.size() - 1);
  for (std::size_t i = 1; i < t.size(); ++i) d.push_back(t[i] - t[i - 1]);
  std::nth_element(d.begin(), d.begin() + static_cast<long>(d.size() / 2), d.end());
  return 1.0 / d[d.size() / 2];
}

double sim_value(const std::vector<double>& x, const SimResult& s, double t) { return sample_uniform(x, s.time.front(), s.dt, t); }

std::pair<std::size_t, std::size_t> index_range(const std::vector<double>& t, double shift, double t0, double t1) {
  const auto a = std::lower_bound(t.begin(), t.end(), t0 - shift) - t.begin();
  const auto b = std::lower_bound(t.begin(), t.end(), t1 - shift) - t.begin();
  return {static_cast<std::size_t>(a), static_cast<std::size_t>(b)};
}

}  // namespace

Comparator::Comparator(const BenchLog& log, const loading::LoadingProgram& program, const CompareOptions& o)
    : program_(program), o_(o) {
  if (log.time.size() < 16) throw std::invalid_argument("the log holds fewer than 16 samples");
  t_log0_ = log.time.front(), t_log1_ = log.time.back();
  for (const Channel& c : log.channels) {
    MeasuredChannel m;
    m.name = c.name, m.quantity = c.quantity, m.unit = c.si_unit, m.sleeper = c.sleeper;
    for (std::size_t i = 0; i < c.values.size(); ++i)
      if (std::isfinite(c.values[i])) m.t.push_back(log.time[i]), m.v.push_back(c.values[i]);
    if (m.t.size() < 16) continue;
    m.rate = median_rate(m.t);
    m.spectral = c.quantity == "acceleration";
    channels_.push_back(std::move(m));
  }
  // Coarse alignment: the measured actuator force against the command.
  for (const char* name : {"F4", "F3", "F5", "P4"})
    if (find(name)) {
      align_channel_ = name;
      break;
    }
  if (align_channel_.empty())
    throw std::invalid_argument("the log has no actuator force (F3–F5) or oil pressure (P4) channel to align the program on");
  const MeasuredChannel& a = *find(align_channel_);
  const int act = align_channel_ == "P4" ? 1 : align_channel_[1] - '3';
  const double dt = 1.0 / a.rate;
  std::vector<double> x;  // measured, resampled uniformly from t_log0
  for (double t = a.t.front(); t <= a.t.back(); t += dt) {
    const auto it = std::lower_bound(a.t.begin(), a.t.end(), t);
    const std::size_t i = std::min<std::size_t>(static_cast<std::size_t>(it - a.t.begin()), a.t.size() - 1);
    x.push_back(a.v[i]);
  }
  // The command over program time [−span, duration + span].
  const double span = a.t.back() - a.t.front();
  const double y0 = -span;
  std::vector<double> y;
  for (double t = y0; t <= program_.duration() + span; t += dt) y.push_back(program_.force(t)[static_cast<std::size_t>(act)]);
  const double lag = xcorr_lag(x, y, y.size());
  coarse_shift_ = y0 + lag * dt - a.t.front();
  if (!std::isfinite(coarse_shift_)) throw std::invalid_argument("the program could not be aligned with the log");

  const loading::Stage* s = program_.main_stage();
  const double m0 = s ? s->start_s : 0.0, m1 = s ? s->start_s + s->duration_s : program_.duration();
  const double split = m0 + o_.train_fraction * (m1 - m0);
  train_ = {std::max(sim_start() + 2 * o_.shift_search_s, t_log0_ + coarse_shift_), split};
  held_ = {split, std::min(m1, t_log1_ + coarse_shift_)};
  if (!(held_.t1 - held_.t0 > 2.0 / std::max(main_frequency(), 0.1)))
    throw std::invalid_argument("the log covers less than two load cycles after the training window: nothing to hold out");
  for (const auto& m : channels_)
    if (m.spectral) {
      train_bands_[m.name] = meas_bands(m, coarse_shift_, train_);
      held_bands_[m.name] = meas_bands(m, coarse_shift_, held_);
    }
}

double Comparator::main_frequency() const {
  const auto* s = program_.main_stage();
  return s ? s->frequency_Hz : 0.0;
}

const MeasuredChannel* Comparator::find(const std::string& name) const {
  for (const auto& c : channels_)
    if (c.name == name) return &c;
  return nullptr;
}

double Comparator::refine_shift(const SimResult& sim) const {
  const MeasuredChannel& a = *find(align_channel_);
  const auto it = sim.channels.find(align_channel_);
  if (it == sim.channels.end()) return coarse_shift_;
  auto sse = [&](double shift) {
    double s = 0.0;
    for (std::size_t i = 0; i < a.t.size(); i += 2) {
      const double r = sim_value(it->second, sim, a.t[i] + shift) - a.v[i];
      s += r * r;
    }
    return s;
  };
  double lo = coarse_shift_ - o_.shift_search_s, hi = coarse_shift_ + o_.shift_search_s;
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  double x1 = hi - g * (hi - lo), x2 = lo + g * (hi - lo), f1 = sse(x1), f2 = sse(x2);
  while (hi - lo > 2e-5) {
    if (f1 < f2) hi = x2, x2 = x1, f2 = f1, x1 = hi - g * (hi - lo), f1 = sse(x1);
    else lo = x1, x1 = x2, f1 = f2, x2 = lo + g * (hi - lo), f2 = sse(x2);
  }
  return 0.5 * (lo + hi);
}

std::vector<double> Comparator::meas_bands(const MeasuredChannel& m, double shift, Window w) const {
  const auto [a, b] = index_range(m.t, shift, w.t0, w.t1);
  std::vector<double> x(m.v.begin() + static_cast<long>(a), m.v.begin() + static_cast<long>(b));
  const auto seg = static_cast<std::size_t>(o_.welch_segment_s * m.rate);
  if (x.size() < seg) throw std::invalid_argument("channel " + m.name + ": the window is shorter than one spectral segment");
  return band_rms(welch(x, m.rate, seg), o_.acc_band_lo, std::min(o_.acc_band_hi, 0.3 * m.rate)).rms;
}

std::vector<double> Comparator::sim_bands(const MeasuredChannel& m, const SimResult& sim, double shift, Window w) const {
  std::vector<double> filtered = sim.channels.at(m.name);
  antialias(filtered, 1.0 / sim.dt, m.rate);  // the DAQ's anti-alias filter
  const auto [a, b] = index_range(m.t, shift, w.t0, w.t1);
  std::vector<double> x;
  x.reserve(b - a);
  for (std::size_t i = a; i < b; ++i) x.push_back(sim_value(filtered, sim, m.t[i] + shift));
  const auto seg = static_cast<std::size_t>(o_.welch_segment_s * m.rate);
  if (x.size() < seg) throw std::invalid_argument("channel " + m.name + ": the window is shorter than one spectral segment");
  return band_rms(welch(x, m.rate, seg), o_.acc_band_lo, std::min(o_.acc_band_hi, 0.3 * m.rate)).rms;
}

double Comparator::channel_nrmse(const MeasuredChannel& m, const SimResult& sim, double shift, Window w) const {
  const auto it = sim.channels.find(m.name);
  if (it == sim.channels.end()) return std::nan("");
  if (m.spectral) {
    const bool is_train = w.t0 == train_.t0 && w.t1 == train_.t1, is_held = w.t0 == held_.t0 && w.t1 == held_.t1;
    const std::vector<double> A = is_train ? train_bands_.at(m.name) : is_held ? held_bands_.at(m.name) : meas_bands(m, shift, w);
    const std::vector<double> B = sim_bands(m, sim, shift, w);
    double num = 0.0, den = 0.0;
    for (std::size_t k = 0; k < A.size(); ++k) num += (B[k] - A[k]) * (B[k] - A[k]), den += A[k] * A[k];
    return den > 0 ? std::sqrt(num / den) : std::nan("");
  }
  const auto [a, b] = index_range(m.t, shift, w.t0, w.t1);
  if (b <= a + 2) return std::nan("");
  double s = 0, s2 = 0, r2 = 0;
  for (std::size_t i = a; i < b; ++i) {
    const double r = sim_value(it->second, sim, m.t[i] + shift) - m.v[i];
    r2 += r * r, s += m.v[i], s2 += m.v[i] * m.v[i];
  }
  const double n = static_cast<double>(b - a);
  const double var = std::max(s2 / n - (s / n) * (s / n), 0.0);
  return var > 0 ? std::sqrt(r2 / n / var) : std::nan("");
}

std::map<std::string, double> Comparator::nrmse(const SimResult& sim, double shift, Window w) const {
  std::map<std::string, double> out;
  for (const auto& m : channels_) {
    const double v = channel_nrmse(m, sim, shift, w);
    if (std::isfinite(v)) out[m.name] = v;
  }
  return out;
}

Comparator::Score Comparator::score(const SimResult& sim) const {
  Score s;
  s.shift = refine_shift(sim);
  s.train = nrmse(sim, s.shift, train_);
  s.held = nrmse(sim, s.shift, held_);
  auto J = [](const std::map<std::string, double>& m) {
    double j = 0;
    for (const auto& [k, v] : m) j += v * v;
    return m.empty() ? 0.0 : j / static_cast<double>(m.size());
  };
  s.J_train = J(s.train), s.J_held = J(s.held);
  return s;
}

Aligned Comparator::aligned(const SimResult& sim, double shift, const std::string& channel, Window w) const {
  Aligned out;
  const MeasuredChannel* m = find(channel);
  const auto it = sim.channels.find(channel);
  if (!m || it == sim.channels.end()) return out;
  const auto [a, b] = index_range(m->t, shift, w.t0, w.t1);
  for (std::size_t i = a; i < b; ++i) {
    out.t.push_back(m->t[i] + shift);
    out.meas.push_back(m->v[i]);
    out.sim.push_back(sim_value(it->second, sim, m->t[i] + shift));
  }
  return out;
}

json Comparator::bands(const SimResult& sim, double shift, const std::string& channel, Window w) const {
  const MeasuredChannel* m = find(channel);
  if (!m || !m->spectral) return nullptr;
  const auto A = meas_bands(*m, shift, w), B = sim_bands(*m, sim, shift, w);
  const auto seg = static_cast<std::size_t>(o_.welch_segment_s * m->rate);
  std::vector<double> dummy(seg, 0.0);
  const auto centres = band_rms(welch(dummy, m->rate, seg), o_.acc_band_lo, std::min(o_.acc_band_hi, 0.3 * m->rate)).centre;
  return {{"centre_Hz", centres}, {"measured_rms", A}, {"simulated_rms", B}};
}

std::map<std::string, double> Comparator::noise_floor(Window w) const {
  std::map<std::string, double> out;
  for (const auto& m : channels_) {
    if (m.spectral) continue;
    const auto [a, b] = index_range(m.t, coarse_shift_, w.t0, w.t1);
    if (b <= a + 8) continue;
    // Sensor noise is white and the signals are oversampled: σ² ≈ var(Δx)/2, less the smooth part
    // estimated from second differences (var(Δ²x) = 6σ² for white noise; take the smaller).
    double d1 = 0, d2 = 0, s = 0, s2 = 0;
    for (std::size_t i = a + 2; i < b; ++i) {
      const double x1 = m.v[i] - m.v[i - 1], x2 = m.v[i] - 2 * m.v[i - 1] + m.v[i - 2];
      d1 += x1 * x1, d2 += x2 * x2;
    }
    for (std::size_t i = a; i < b; ++i) s += m.v[i], s2 += m.v[i] * m.v[i];
    const double n = static_cast<double>(b - a);
    const double sigma2 = std::min(d1 / (n - 2) / 2.0, d2 / (n - 2) / 6.0);
    const double var = s2 / n - (s / n) * (s / n);
    if (var > 0) out[m.name] = std::sqrt(sigma2 / var);
  }
  return out;
}

json Comparator::metrics(const SimResult& sim, double shift, Window w) const {
  json out = json::object();
  const double f0 = main_frequency();
  for (const auto& m : channels_) {
    const auto sit = sim.channels.find(m.name);
    if (sit == sim.channels.end()) continue;
    json c{{"quantity", m.quantity}, {"unit", m.unit}, {"rate_Hz", m.rate}};
    c["nrmse"] = channel_nrmse(m, sim, shift, w);
    if (m.spectral) {
      c["nrmse_basis"] = "third-octave band RMS";
      c["bands"] = bands(sim, shift, m.name, w);
    } else {
      c["nrmse_basis"] = "samples";
    }
    const Aligned al = aligned(sim, shift, m.name, w);
    if (al.t.size() < 32) {
      out[m.name] = c;
      continue;
    }
    auto stats = [](const std::vector<double>& x) {
      double mn = x[0], mx = x[0], s = 0, s2 = 0;
      for (double v : x) mn = std::min(mn, v), mx = std::max(mx, v), s += v, s2 += v * v;
      const double n = static_cast<double>(x.size());
      return std::array<double, 3>{mx - mn, std::sqrt(std::max(s2 / n - (s / n) * (s / n), 0.0)), std::max(std::abs(mn), std::abs(mx))};
    };
    const auto sm = stats(al.meas), ss = stats(al.sim);
    c["peak_measured"] = sm[2], c["peak_simulated"] = ss[2];
    c["peak_ratio"] = sm[2] > 0 ? ss[2] / sm[2] : std::nan("");
    c["rms_ratio"] = sm[1] > 0 ? ss[1] / sm[1] : std::nan("");
    if (f0 > 0 && (al.t.back() - al.t.front()) * f0 >= 2.0) {
      const int trend = (m.quantity == "settlement" || m.quantity == "ballast_displacement" || m.quantity == "displacement") ? 3 : 0;
      const Harmonics hm = fit_harmonics(al.t, al.meas, f0, 3, trend), hs = fit_harmonics(al.t, al.sim, f0, 3, trend);
      json h = json::array();
      for (int k = 0; k < 3; ++k) {
        double dphi = (hs.phase[k] - hm.phase[k]) * 180.0 / std::numbers::pi;
        while (dphi > 180) dphi -= 360;
        while (dphi < -180) dphi += 360;
        h.push_back({{"harmonic", k + 1}, {"frequency_Hz", f0 * (k + 1)}, {"amplitude_measured", hm.amplitude[k]},
                     {"amplitude_simulated", hs.amplitude[k]},
                     {"amplitude_ratio", hm.amplitude[k] > 0 ? hs.amplitude[k] / hm.amplitude[k] : std::nan("")},
                     {"phase_difference_deg", dphi}});
      }
      c["harmonics"] = h;
      // Coherence and residual spectrum on segments of four load cycles.
      const auto seg = static_cast<std::size_t>(4.0 / f0 * m.rate);
      if (al.t.size() >= 2 * seg && !m.spectral) {
        const Spectrum coh = coherence(al.meas, al.sim, m.rate, seg);
        std::size_t k0 = 0;
        for (std::size_t k = 0; k < coh.f.size(); ++k)
          if (std::abs(coh.f[k] - f0) < std::abs(coh.f[k0] - f0)) k0 = k;
        c["coherence_at_f0"] = coh.psd[k0];
        std::vector<double> res(al.t.size());
        for (std::size_t i = 0; i < res.size(); ++i) res[i] = al.sim[i] - al.meas[i];
        const Spectrum rs = welch(res, m.rate, seg);
        double total = 0, slow = 0, at_h = 0;
        std::size_t kp = 1;
        for (std::size_t k = 1; k < rs.f.size(); ++k) {
          total += rs.psd[k];
          if (rs.f[k] < 0.5 * f0) slow += rs.psd[k];
          for (int hh = 1; hh <= 3; ++hh)
            if (std::abs(rs.f[k] - hh * f0) < 0.3 * f0) at_h += rs.psd[k];
          if (rs.psd[k] > rs.psd[kp]) kp = k;
        }
        c["residual_spectrum"] = {{"peak_Hz", rs.f[kp]},
                                  {"share_below_half_f0", total > 0 ? slow / total : 0.0},
                                  {"share_at_harmonics", total > 0 ? at_h / total : 0.0}};
      }
    }
    if (m.quantity == "settlement") {
      // Settlement curve: the mean over each load cycle against the cycle count, Sato's law.
      std::vector<double> N, Sm, Ss;
      const double c0 = program_.cycles_at(al.t.front());
      double acc_m = 0, acc_s = 0;
      int n = 0;
      double cur = std::floor(c0);
      for (std::size_t i = 0; i < al.t.size(); ++i) {
        const double cyc = program_.cycles_at(al.t[i]);
        if (std::floor(cyc) != cur) {
          if (n > 0 && cur >= 0) N.push_back(cur + 1), Sm.push_back(acc_m / n), Ss.push_back(acc_s / n);
          cur = std::floor(cyc), acc_m = acc_s = 0, n = 0;
        }
        acc_m += al.meas[i], acc_s += al.sim[i], ++n;
      }
      if (N.size() >= 4) {
        const SettlementFit fm = fit_sato(N, Sm), fs = fit_sato(N, Ss);
        auto js = [](const SettlementFit& f) {
          return json{{"gamma_m", f.gamma}, {"alpha_per_cycle", f.alpha}, {"beta_m_per_cycle", f.beta}, {"rms_m", f.rms}};
        };
        c["settlement_law"] = {{"law", "S = gamma (1 - exp(-alpha N)) + beta N (Sato)"}, {"measured", js(fm)}, {"simulated", js(fs)},
                               {"final_measured_m", Sm.back()}, {"final_simulated_m", Ss.back()}};
      }
    }
    out[m.name] = c;
  }
  return out;
}

}  // namespace bedtwin::analysis
