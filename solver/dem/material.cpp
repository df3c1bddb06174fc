#include "solver/dem/material.h"

#include <cmath>
#include <numbers>
#include <stdexcept>

namespace bedtwin::dem {

const char* to_string(RollingModel m) {
  switch (m) {
    case RollingModel::kNone: return "none";
    case RollingModel::kConstantTorque: return "cdt";
    case RollingModel::kEpsd: return "epsd";
  }
  return "?";
}

RollingModel rolling_model_from_string(const std::string& s) {
  if (s == "none") return RollingModel::kNone;
  if (s == "cdt" || s == "constant_torque") return RollingModel::kConstantTorque;
  if (s == "epsd") return RollingModel::kEpsd;
  throw std::invalid_argument("unknown rolling model '" + s + "' (expected none, cdt or epsd)");
}

double restitution_beta(double e) {
  if (!(e > 0.0 && e <= 1.0)) throw std::invalid_argument("restitution must be in (0, 1]");
  const double le = std::log(e);
  return le / std::sqrt(le * le + std::numbers::pi * std::numbers::pi);
}

int MaterialTable::add(const Material& m) {
  if (!(m.youngs_modulus > 0.0)) throw std::invalid_argument("material '" + m.name + "': youngs_modulus must be > 0");
  if (!(m.poisson_ratio > -1.0 && m.poisson_ratio < 0.5))
    throw std::invalid_argument("material '" + m.name + "': poisson_ratio must be in (-1, 0.5)");
  if (!(m.density >= 0.0)) throw std::invalid_argument("material '" + m.name + "': density must be >= 0");
  const std::size_t n_old = materials_.size();
  std::vector<PairProperties> props((n_old + 1) * (n_old + 1), default_pair_);
  std::vector<bool> expl((n_old + 1) * (n_old + 1), false);
  for (std::size_t a = 0; a < n_old; ++a)
    for (std::size_t b = 0; b < n_old; ++b) {
      props[a * (n_old + 1) + b] = props_[a * n_old + b];
      expl[a * (n_old + 1) + b] = explicit_[a * n_old + b];
    }
  materials_.push_back(m);
  props_ = std::move(props);
  explicit_ = std::move(expl);
  rebuild();
  return static_cast<int>(n_old);
}

int MaterialTable::find(const std::string& name) const {
  for (std::size_t i = 0; i < materials_.size(); ++i)
    if (materials_[i].name == name) return static_cast<int>(i);
  return -1;
}

void MaterialTable::set_pair(int a, int b, const PairProperties& p) {
  if (a < 0 || b < 0 || a >= size() || b >= size()) throw std::out_of_range("material pair index");
  if (!(p.sliding_friction >= 0.0)) throw std::invalid_argument("sliding_friction must be >= 0");
  if (!(p.rolling_friction >= 0.0)) throw std::invalid_argument("rolling_friction must be >= 0");
  restitution_beta(p.restitution);  // validates
  props_[index(a, b)] = p;
  props_[index(b, a)] = p;
  explicit_[index(a, b)] = explicit_[index(b, a)] = true;
  rebuild();
}

void MaterialTable::rebuild() {
  const std::size_t n = materials_.size();
  laws_.assign(n * n, PairLaw{});
  for (std::size_t a = 0; a < n; ++a)
    for (std::size_t b = 0; b < n; ++b) {
      if (!explicit_[a * n + b]) props_[a * n + b] = default_pair_;
      const Material& ma = materials_[a];
      const Material& mb = materials_[b];
      const PairProperties& p = props_[a * n + b];
      const double ga = ma.youngs_modulus / (2.0 * (1.0 + ma.poisson_ratio));
      const double gb = mb.youngs_modulus / (2.0 * (1.0 + mb.poisson_ratio));
      PairLaw& l = laws_[a * n + b];
      l.e_star = 1.0 / ((1.0 - ma.poisson_ratio * ma.poisson_ratio) / ma.youngs_modulus +
                        (1.0 - mb.poisson_ratio * mb.poisson_ratio) / mb.youngs_modulus);
      l.g_star = 1.0 / ((2.0 - ma.poisson_ratio) / ga + (2.0 - mb.poisson_ratio) / gb);
      l.beta = restitution_beta(p.restitution);
      l.st_over_sn = 4.0 * l.g_star / l.e_star;
      l.sqrt_st_over_sn = std::sqrt(l.st_over_sn);
      l.mu_s = p.sliding_friction;
      l.mu_r = p.rolling_friction;
      l.rolling = p.rolling_friction > 0.0 ? p.rolling : RollingModel::kNone;
      l.rolling_damping_ratio = p.rolling_damping_ratio;
    }
}

}  // namespace bedtwin::dem
