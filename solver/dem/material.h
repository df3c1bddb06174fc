#pragma once
// Materials and per-pair contact properties.
//
// Each pair of materials (ballast–ballast, ballast–sleeper, ballast–pad, ballast–base, ...)
// carries its own restitution, sliding friction and rolling friction; the elastic constants
// come from the two materials. Effective values follow Hertz–Mindlin theory as used by EDEM
// and LIGGGHTS:
//   1/E* = (1-ν1²)/E1 + (1-ν2²)/E2,   1/G* = (2-ν1)/G1 + (2-ν2)/G2,   G = E / (2(1+ν)).
#include <cstdint>
#include <string>
#include <vector>

namespace bedtwin::dem {

struct Material {
  std::string name;
  double youngs_modulus = 0.0;  // Pa
  double poisson_ratio = 0.0;   // -
  double density = 0.0;         // kg/m³ (0 for walls)
};

enum class RollingModel : std::uint8_t {
  kNone = 0,
  kConstantTorque = 1,  // EDEM "standard rolling friction": τ_i = −μ_r F_n R_i ω̂_i
  kEpsd = 2,            // elastic-plastic spring-dashpot (Ai et al. 2011, model C)
};

const char* to_string(RollingModel m);
RollingModel rolling_model_from_string(const std::string& s);  // throws std::invalid_argument

struct PairProperties {
  double restitution = 0.6;       // normal coefficient of restitution e, 0 < e <= 1
  double sliding_friction = 0.5;  // μ_s
  double rolling_friction = 0.0;  // μ_r
  RollingModel rolling = RollingModel::kConstantTorque;
  double rolling_damping_ratio = 0.0;  // η_r of the EPSD dashpot (0: spring-plastic only)
};

// Constants the contact kernels need, derived once per pair of materials.
struct PairLaw {
  double e_star = 0.0;  // effective Young's modulus E*
  double g_star = 0.0;  // effective shear modulus G*
  double beta = 0.0;    // ln e / sqrt(ln²e + π²)  (≤ 0)
  double st_over_sn = 0.0;       // S_t/S_n = 4 G*/E*
  double sqrt_st_over_sn = 0.0;  // √(S_t/S_n) = √(4 G*/E*): tangential dashpot from the normal one
  double mu_s = 0.0;
  double mu_r = 0.0;
  RollingModel rolling = RollingModel::kNone;
  double rolling_damping_ratio = 0.0;
};

double restitution_beta(double restitution);

class MaterialTable {
 public:
  // Adds a material, returns its index. Pairs default to `defaults` until set.
  int add(const Material& m);
  void set_pair(int a, int b, const PairProperties& p);
  void set_default_pair(const PairProperties& p) { default_pair_ = p; rebuild(); }

  int size() const { return static_cast<int>(materials_.size()); }
  const Material& material(int i) const { return materials_.at(i); }
  int find(const std::string& name) const;  // -1 when absent
  const PairProperties& pair(int a, int b) const { return props_[index(a, b)]; }
  const PairLaw& law(int a, int b) const { return laws_[index(a, b)]; }

 private:
  std::size_t index(int a, int b) const { return static_cast<std::size_t>(a) * materials_.size() + b; }
  void rebuild();

  std::vector<Material> materials_;
  std::vector<PairProperties> props_;
  std::vector<bool> explicit_;
  std::vector<PairLaw> laws_;
  PairProperties default_pair_;
};

}  // namespace bedtwin::dem
