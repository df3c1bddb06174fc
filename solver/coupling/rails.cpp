#include "solver/coupling/rails.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include "solver/mfbd/state_json.h"

namespace bedtwin::coupling {

namespace {
mfbd::Vec json_vec(const nlohmann::json& j, const char* key, Eigen::Index n) { return mfbd::vector_from_json(j, key, n, "rails state"); }
}  // namespace

TrackRails::TrackRails(const mfbd::RailSection& section, const RailPad& pad, int rails, double length, double max_element,
                       std::vector<RailSeat> seats, double dt, const mfbd::AlphaParameters& integrator, double gravity)
    : pad_(pad), seats_(std::move(seats)), dt_(dt) {
  if (rails < 1 || rails > 2) throw std::invalid_argument("rails: one or two rails");
  if (!(pad.stiffness > 0) || !(pad.damping >= 0) || !std::isfinite(pad.stiffness) || !std::isfinite(pad.damping))
    throw std::invalid_argument("rails: the rail pad needs a stiffness > 0 and a damping ≥ 0");
  if (!(max_element > 0) || !(length > 0) || !(dt > 0)) throw std::invalid_argument("rails: length, element and step must be > 0");
  // The coarsest equal division of the rail that is no longer than max_element and puts a node
  // on every seat: the seats lie on a grid of the bed's sleepers, so try divisions in turn.
  int elements = static_cast<int>(std::ceil(length / max_element - 1e-9));
  const auto on_nodes = [&](int e) {
    for (const auto& s : seats_) {
      const double i = s.x / (length / e);
      if (std::abs(i - std::round(i)) > 1e-9) return false;  // RailOnSupports::node_at's tolerance
    }
    return true;
  };
  const int limit = elements * 64;
  while (elements <= limit && !on_nodes(elements)) ++elements;
  if (elements > limit) throw std::invalid_argument(
        "rails: the seats do not fall on a common grid of the rail (sleepers not evenly spaced, or an overhang that is no whole "
        "division of their spacing)");
  for (const auto& s : seats_) {
    if (s.rail < 0 || s.rail >= rails) throw std::invalid_argument("rails: a seat on rail " + std::to_string(s.rail));
    if (s.x < -1e-9 || s.x > length + 1e-9) throw std::invalid_argument("rails: a seat at " + std::to_string(s.x) + " m, off the rail");
    double w = 0;
    for (const auto& [dof, b] : s.weights) w += b;
    if (s.sleeper >= 0 && std::abs(w - 1.0) > 1e-9) throw std::invalid_argument("rails: a seat's plate weights do not add up to 1");
  }
  for (int r = 0; r < rails; ++r) {
    std::vector<mfbd::RailSupport> sup;
    for (const auto& s : seats_)
      if (s.rail == r) sup.push_back({s.x, pad.stiffness, pad.damping});
    if (sup.size() < 2) throw std::invalid_argument("rails: each rail needs at least two seats");
    Rail rail{mfbd::RailOnSupports(section, length, elements, sup), nullptr, {}, {}, {}};
    const int n = rail.beam.dofs();
    mfbd::Vec ones = mfbd::Vec::Zero(n);
    for (int i = 0; i < rail.beam.nodes(); ++i) ones(mfbd::RailOnSupports::w_dof(i)) = 1.0;
    rail.gravity = gravity * (rail.beam.M() * ones);  // w is down: the weight pushes +w
    rail.dyn = std::make_unique<mfbd::LinearDynamics>(rail.beam.M(), rail.beam.C(), rail.beam.K(), std::vector<char>(n, 0), dt, integrator);
    rail.dyn->set_state(mfbd::Vec::Zero(n), mfbd::Vec::Zero(n), rail.gravity);
    rail.u_prev = mfbd::Vec::Zero(n);
    rail.v_prev = mfbd::Vec::Zero(n);
    rails_.push_back(std::move(rail));
  }
  for (const auto& s : seats_) seat_node_.push_back(rails_[static_cast<std::size_t>(s.rail)].beam.node_at(s.x));
}

void TrackRails::add_seat_terms(int sleeper, mfbd::SpMat& K, mfbd::SpMat& C, double rayleigh_beta) const {
  std::vector<Eigen::Triplet<double>> tk, tc;
  const double c = pad_.damping - rayleigh_beta * pad_.stiffness;
  for (const auto& s : seats_) {
    if (s.sleeper != sleeper) continue;
    for (const auto& [i, bi] : s.weights) {
      if (i < 0 || i >= K.rows()) throw std::invalid_argument("rails: a seat's plate DOF " + std::to_string(i) + " is not on its sleeper");
      for (const auto& [j, bj] : s.weights) {
        tk.emplace_back(i, j, pad_.stiffness * bi * bj);
        if (c != 0.0) tc.emplace_back(i, j, c * bi * bj);
      }
    }
  }
  mfbd::SpMat dk(K.rows(), K.cols()), dc(K.rows(), K.cols());
  dk.setFromTriplets(tk.begin(), tk.end());
  dc.setFromTriplets(tc.begin(), tc.end());
  K += dk;
  if (C.rows() == 0) C.resize(K.rows(), K.cols());
  C += dc;
}

double TrackRails::seat_z(const RailSeat& s, const mfbd::Vec& u) const {
  double z = 0;
  for (const auto& [dof, b] : s.weights) z += b * u(dof);
  return z;
}

mfbd::Vec TrackRails::rail_load(int r, const std::vector<const mfbd::Vec*>& u, const std::vector<const mfbd::Vec*>& v) const {
  // The rail's load at t + Δt: its weight and the pads' far ends, w_s = −z_s predicted as
  // z_s + Δt ż_s from the sleepers' state at t (a fixed sleeper's is zero).
  const Rail& rail = rails_[static_cast<std::size_t>(r)];
  mfbd::Vec F = rail.gravity;
  for (std::size_t k = 0; k < seats_.size(); ++k) {
    const RailSeat& s = seats_[k];
    if (s.rail != r || s.sleeper < 0) continue;
    const auto i = static_cast<std::size_t>(s.sleeper);
    if (i >= u.size() || i >= v.size()) throw std::invalid_argument("rails: no state given for flexible sleeper " + std::to_string(s.sleeper));
    const double z = seat_z(s, *u[i]), zd = seat_z(s, *v[i]);
    F(mfbd::RailOnSupports::w_dof(seat_node_[k])) -= pad_.stiffness * (z + dt_ * zd) + pad_.damping * zd;
  }
  return F;
}

void TrackRails::step(const std::vector<const mfbd::Vec*>& u, const std::vector<const mfbd::Vec*>& v) {
  for (int r = 0; r < rails(); ++r) {
    Rail& rail = rails_[static_cast<std::size_t>(r)];
    const mfbd::Vec F = rail_load(r, u, v);
    rail.u_prev = rail.dyn->u();
    rail.v_prev = rail.dyn->v();
    rail.dyn->step(F);
  }
  t_prev_ = t_;
  t_ = rails_.front().dyn->time();
}

void TrackRails::add_sleeper_load(int sleeper, double t, mfbd::Vec& F) const {
  const double tol = 1e-9 * dt_;
  const bool now = std::abs(t - t_) <= tol, before = std::abs(t - t_prev_) <= tol && t_ > t_prev_;
  if (!now && !before && std::abs(t) > tol)
    throw std::logic_error("rails: a sleeper's load asked for at t = " + std::to_string(t) + " s, the rails at " + std::to_string(t_) + " s");
  for (std::size_t k = 0; k < seats_.size(); ++k) {
    const RailSeat& s = seats_[k];
    if (s.sleeper != sleeper) continue;
    const Rail& rail = rails_[static_cast<std::size_t>(s.rail)];
    const int d = mfbd::RailOnSupports::w_dof(seat_node_[k]);
    // z_r = −w; at t = 0 (before the first step) the rails rest at zero.
    double zr = 0, zrd = 0;
    if (now) zr = -rail.dyn->u()(d), zrd = -rail.dyn->v()(d);
    else if (before) zr = -rail.u_prev(d), zrd = -rail.v_prev(d);
    const double f = pad_.stiffness * zr + pad_.damping * zrd;
    for (const auto& [dof, b] : s.weights) F(dof) += b * f;
  }
}

double TrackRails::seat_force(int sleeper, const mfbd::Vec& u, const mfbd::Vec& v) const {
  double f = 0;
  for (std::size_t k = 0; k < seats_.size(); ++k) {
    const RailSeat& s = seats_[k];
    if (s.sleeper != sleeper) continue;
    const Rail& rail = rails_[static_cast<std::size_t>(s.rail)];
    const int d = mfbd::RailOnSupports::w_dof(seat_node_[k]);
    f += pad_.stiffness * (seat_z(s, u) + rail.dyn->u()(d)) + pad_.damping * (seat_z(s, v) + rail.dyn->v()(d));
  }
  return f;
}

std::vector<double> TrackRails::seat_forces(const std::vector<const mfbd::Vec*>& u, const std::vector<const mfbd::Vec*>& v) const {
  std::vector<double> f;
  for (std::size_t k = 0; k < seats_.size(); ++k) {
    const RailSeat& s = seats_[k];
    const Rail& rail = rails_[static_cast<std::size_t>(s.rail)];
    const int d = mfbd::RailOnSupports::w_dof(seat_node_[k]);
    double zs = 0, zsd = 0;
    if (s.sleeper >= 0) zs = seat_z(s, *u[static_cast<std::size_t>(s.sleeper)]), zsd = seat_z(s, *v[static_cast<std::size_t>(s.sleeper)]);
    f.push_back(pad_.stiffness * (rail.dyn->u()(d) + zs) + pad_.damping * (rail.dyn->v()(d) + zsd));
  }
  return f;
}

double TrackRails::deflection(int seat) const {
  const auto k = static_cast<std::size_t>(seat);
  return rails_[static_cast<std::size_t>(seats_.at(k).rail)].dyn->u()(mfbd::RailOnSupports::w_dof(seat_node_[k]));
}

double TrackRails::mass() const {
  double m = 0;
  for (const auto& r : rails_) {
    mfbd::Vec ones = mfbd::Vec::Zero(r.beam.dofs());
    for (int i = 0; i < r.beam.nodes(); ++i) ones(mfbd::RailOnSupports::w_dof(i)) = 1.0;
    m += ones.dot(r.beam.M() * ones);
  }
  return m;
}

nlohmann::json TrackRails::state() const {
  nlohmann::json st = {{"t", t_}, {"t_prev", t_prev_}, {"rails", nlohmann::json::array()}};
  for (const auto& r : rails_)
    st["rails"].push_back({{"u", mfbd::vector_to_json(r.dyn->u())}, {"v", mfbd::vector_to_json(r.dyn->v())}, {"a", mfbd::vector_to_json(r.dyn->a())},
                           {"F", mfbd::vector_to_json(r.dyn->last_load())}, {"u_prev", mfbd::vector_to_json(r.u_prev)}, {"v_prev", mfbd::vector_to_json(r.v_prev)}});
  return st;
}

void TrackRails::restore(const nlohmann::json& st) {
  const auto& rs = st.at("rails");
  if (rs.size() != rails_.size())
    throw std::runtime_error("rails state: " + std::to_string(rs.size()) + " rails saved, the scene has " + std::to_string(rails_.size()));
  t_ = st.at("t").get<double>();
  t_prev_ = st.at("t_prev").get<double>();
  for (std::size_t i = 0; i < rails_.size(); ++i) {
    Rail& r = rails_[i];
    const Eigen::Index n = r.beam.dofs();
    r.dyn->set_raw_state(json_vec(rs[i], "u", n), json_vec(rs[i], "v", n), json_vec(rs[i], "a", n), json_vec(rs[i], "F", n), t_);
    r.u_prev = json_vec(rs[i], "u_prev", n);
    r.v_prev = json_vec(rs[i], "v_prev", n);
  }
}

}  // namespace bedtwin::coupling
