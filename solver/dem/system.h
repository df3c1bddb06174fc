#pragma once
// The DEM system: rigid bodies made of one sphere (free spheres) or many (clumps), plane walls,
// a Verlet neighbour list on a cell grid, the Hertz–Mindlin contact law and a velocity-Verlet
// integrator. Hot data is kept as structures of arrays; every parallel loop writes only to its
// own slots and every sum is taken in a fixed order, so results are bitwise identical for any
// thread count.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "solver/dem/chunk_clock.h"
#include "solver/dem/clump.h"
#include "solver/dem/contact_law.h"
#include "solver/dem/contact_law_packed.h"
#include "solver/dem/material.h"
#include "solver/dem/mesh.h"

namespace bedtwin::dem {

using Quat = Eigen::Quaterniond;

struct Settings {
  Vec3 gravity = Vec3(0.0, 0.0, -9.81);
  double dt = 1e-5;                    // s
  double skin = -1.0;                  // m; < 0: 0.5 × smallest sphere radius
  double max_dt_fraction = 0.5;        // refuse dt above this fraction of the Rayleigh step
  double max_velocity = 100.0;         // m/s; faster bodies stop the run
  double max_overlap_fraction = 0.25;  // overlap / smaller radius beyond which the run stops
  int threads = 1;
  // Every this many neighbour-list rebuilds, bodies are renumbered in cell order so that
  // neighbours sit close in memory (0: never). Body slots then change; `body_id` keeps the
  // number a body was created with.
  int sort_every_rebuilds = 0;
  // Thread chunks of about equal work (frozen bodies count little) instead of equal length;
  // results are the same either way (the benchmarks compare the two).
  bool balance_threads = true;
};

// Raised when a run becomes unphysical; the message names the body or contact.
class BlowUpError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct EnergyReport {
  double kinetic_translational = 0.0;
  double kinetic_rotational = 0.0;
  double gravitational = 0.0;  // −m g·x, zero at the origin
  double elastic_normal = 0.0;
  double elastic_tangential = 0.0;  // ½ S_t |ξ|² (Mindlin's spring, current stiffness)
  double elastic_rolling = 0.0;     // ½ |M_r|² / k_r (EPSD)
  double dissipated = 0.0;          // damping, sliding and rolling friction, since the start
  double external_work = 0.0;       // work of external forces and moving walls, since the start
  // Energy put into contact springs by their stiffness following the overlap (Mindlin no-slip
  // and EPSD are not conservative), since the start.
  double model_work = 0.0;
  double total() const {
    return kinetic_translational + kinetic_rotational + gravitational + elastic_normal +
           elastic_tangential + elastic_rolling + dissipated - external_work - model_work;
  }
};

struct ContactStats {
  std::size_t sphere_sphere = 0;  // touching pairs (not counting same-clump spheres)
  std::size_t sphere_wall = 0;
  double max_overlap_fraction = 0.0;  // largest overlap / smaller radius among current contacts
  double mean_contacts_per_sphere = 0.0;  // 2 × pairs + wall contacts, per sphere
  std::size_t neighbour_pairs = 0;        // candidate pairs in the Verlet list
};

struct Plane {
  Vec3 point;
  Vec3 normal;  // unit, pointing into the domain
  Vec3 velocity = Vec3::Zero();  // rigid translation (prescribed, or its support's motion)
  int material = 0;
};

// A plane that rides on a support along its normal: a body of `mass` joined to fixed ground by
// a spring of `stiffness` and a dashpot of `damping` in parallel (a compliant, damped
// foundation: a subgrade under a bed). The spring holds the load the stones put on the plane
// when the support engages, so the plane starts at rest in equilibrium and moves with the
// changes of that load: m ü = −(P − P₀) − k u − c u̇, u along the normal from where it engaged,
// P the stones' load on it (along −normal).
struct PlaneSupport {
  double mass = 0.0;       // kg
  double stiffness = 0.0;  // N/m
  double damping = 0.0;    // N s/m
};

class DemSystem {
 public:
  DemSystem(MaterialTable materials, Settings settings);

  // --- building ----------------------------------------------------------------------------
  int add_sphere(const Vec3& x, double radius, int material, const Vec3& v = Vec3::Zero(),
                 const Vec3& omega = Vec3::Zero());
  int add_clump(const ClumpShape& shape, int material, const Vec3& x,
                const Quat& q = Quat::Identity(), const Vec3& v = Vec3::Zero(),
                const Vec3& omega = Vec3::Zero());
  int add_plane(const Vec3& point, const Vec3& normal, int material);
  // Periodic boundary on an axis (0 = x, 1 = y, 2 = z): bodies leaving [lo, hi) re-enter on the
  // other side and contacts see the nearest image. The period must exceed twice the largest
  // sphere diameter plus the skin.
  void set_periodic(int axis, double lo, double hi);
  bool periodic(int axis) const { return periodic_[axis]; }
  double period_lo(int axis) const { return period_lo_[axis]; }
  double period_length(int axis) const { return period_len_[axis]; }
  // Position without the periodic wraps (for displacement and settlement).
  Vec3 body_unwrapped_position(int b) const;
  void set_plane_velocity(int wall, const Vec3& v);
  // The plane rides on `support` from now on (see PlaneSupport), engaged under the stones' load
  // from the last force evaluation (none before the first step). It replaces a prescribed
  // velocity. Like the planes, the support and its motion are state: a checkpoint carries them.
  void support_plane(int wall, const PlaneSupport& support);
  bool plane_supported(int wall) const { return plane_support_.at(wall).on; }
  // The stones' load on a plane along −normal (N, compressive positive), from the last force
  // evaluation; and a supported plane's displacement along its normal since it engaged (m).
  double plane_load(int wall) const;
  double plane_displacement(int wall) const { return plane_support_.at(wall).u; }
  double plane_preload(int wall) const { return plane_support_.at(wall).preload; }  // the load its spring holds at u = 0
  void set_external_load(int body, const Vec3& force, const Vec3& torque);
  // Triangle-mesh walls. The mesh's topology is built here when missing.
  int add_mesh(TriangleMesh mesh, int material);
  // The mesh stops being a wall (its triangles go; contacts on it end at the next step). Its slot
  // and vertices stay, so mesh indices and checkpoints keep their layout: a rigid sleeper box of
  // a saved bed retired for a flexible sleeper in its place.
  void retire_mesh(int mesh);
  // Rigid translation of a mesh at a prescribed velocity (vertices move every step).
  void set_mesh_velocity(int mesh, const Vec3& v);
  // Rigid rotation of a mesh at a prescribed angular velocity `omega` (rad/s) about an axis
  // through `centre`, from now on; the centre itself moves at the mesh's velocity
  // (set_mesh_velocity). Vertices are placed from their positions at this call and the elapsed
  // time by the exact rotation (no drift over many steps); vertex velocities v + ω × (x − c)
  // enter the contacts' relative velocity. Part of the fingerprint: a checkpoint continues only
  // a system given the same motion.
  void set_mesh_rotation(int mesh, const Vec3& omega, const Vec3& centre);
  // Vertices set from outside (for example a flexible sleeper), with their velocities.
  void set_mesh_vertices(int mesh, const std::vector<Vec3>& positions, const std::vector<Vec3>& velocities);
  const TriangleMesh& mesh(int m) const { return meshes_.at(m); }
  int mesh_count() const { return static_cast<int>(meshes_.size()); }
  // Loads on a mesh from the last force evaluation: the total force, and that force split on
  // the vertices with the barycentric weights of each contact point (sums to the total).
  Vec3 mesh_force(int m) const;
  const std::vector<Vec3>& mesh_vertex_forces(int m) const { return mesh_vertex_forces_.at(m); }
  // Every contact on mesh m from the last force evaluation, in sphere order: the triangle, the
  // contact point and the force on the mesh (for a consistent transfer to a finite-element body).
  struct MeshLoad {
    int tri;
    Vec3 point;
    Vec3 force;
    Vec3 bary = Vec3::Zero();  // barycentric weights of the point on the triangle
    Vec3 normal = Vec3::Zero();  // contact normal, from the mesh towards the particle
    double stiffness = 0.0;      // tangent normal stiffness S_n = dF_n/dδ (N/m)
    double damping = 0.0;        // normal dashpot −dF_n/dv_n (N s/m)
    // Tangential spring S_t and dashpot of a sticking contact (zero while it slides): the
    // tangent of the force against the mesh's motion in the contact plane.
    double tangent_stiffness = 0.0, tangent_damping = 0.0;
  };
  std::vector<MeshLoad> mesh_loads(int m) const;

  // --- running -----------------------------------------------------------------------------
  void step();
  void run(std::int64_t steps, const std::function<void(std::int64_t)>& each_step = {});

  // Rayleigh time step of the smallest sphere: π R √(ρ/G) / (0.1631 ν + 0.8766).
  double rayleigh_time_step() const;
  void set_threads(int n);
  // Changes gravity from the next step (a slowly tilted plate is a rotated gravity); the
  // gravitational energy is then measured in the new field.
  void set_gravity(const Vec3& g) { settings_.gravity = g; }
  // Replaces the materials and the time step from the next step, keeping the state and the
  // contact history (a stiffness ramp on a settled packing). The table must hold the same
  // materials by name and density (the particles' masses stay); throws otherwise, or when dt
  // exceeds the Rayleigh limit of the new materials. The clock stays within a step (the step
  // count is rescaled).
  void set_materials(MaterialTable materials, double dt);

  // --- state -------------------------------------------------------------------------------
  int body_count() const { return static_cast<int>(b_mass_.size()); }
  int sphere_count() const { return static_cast<int>(s_r_.size()); }
  std::int64_t step_count() const { return step_; }
  double time() const { return static_cast<double>(step_) * settings_.dt; }
  const Settings& settings() const { return settings_; }
  const MaterialTable& materials() const { return materials_; }

  const Vec3& body_position(int b) const { sync_lone_bodies(); return b_x_[b]; }
  const Vec3& body_velocity(int b) const { sync_lone_bodies(); return b_v_[b]; }
  const Vec3& body_angular_velocity(int b) const { sync_lone_bodies(); return b_w_[b]; }
  const Vec3& body_angular_momentum(int b) const { return b_l_[b]; }
  const Quat& body_orientation(int b) const { return b_q_[b]; }
  double body_mass(int b) const { return b_mass_[b]; }
  const Vec3& body_force(int b) const { return b_f_[b]; }
  const Vec3& body_torque(int b) const { return b_t_[b]; }
  bool body_is_clump(int b) const { return b_nsph_[b] > 1 || b_clump_[b]; }
  int body_id(int b) const { return b_id_[b]; }  // creation number of the body in slot b
  // Renumbers bodies and spheres in cell order (keeping contact history); see Settings.
  void sort_spatially();
  void set_body_velocity(int b, const Vec3& v);
  // Moves a body (its spheres with it) and stops it, from the next step (for setting a stone
  // aside: with set_body_frozen, a stone out of the bed where it touches nothing).
  void set_body_position(int b, const Vec3& x);
  // A frozen body stands still (its velocities are set to zero) and the contacts between two
  // frozen bodies are not evaluated: they are held as they stand, history included, so that a
  // thawed body continues them. Its contacts with free bodies, walls and meshes act on those in
  // full; a frozen body keeps the forces of its last free step (body_force reads them, and its
  // first half-kick when thawed uses them: a thawed body continues as one stopped where it stood,
  // as long as its surroundings did not change; its kinetic energy at freezing is booked as
  // negative external work). For raining a heap
  // layer by layer: the buried part stops costing time. Saved in checkpoints.
  void set_body_frozen(int b, bool frozen);
  bool body_frozen(int b) const { return b_frozen_[b] != 0; }
  int frozen_count() const;
  void set_body_angular_velocity(int b, const Vec3& w);

  const Vec3& sphere_position(int s) const { return s_x_[s]; }
  const Vec3& sphere_velocity(int s) const { return s_v_[s]; }
  double sphere_radius(int s) const { return s_r_[s]; }
  int sphere_body(int s) const { return s_body_[s]; }
  int sphere_material(int s) const { return s_mat_[s]; }
  const Vec3& sphere_force(int s) const { return s_f_[s]; }

  const std::vector<Plane>& planes() const { return planes_; }

  EnergyReport energy() const;
  ContactStats contact_stats() const;

  // Contacts currently touching, for force-network output.
  struct ContactView {
    int i, j;         // spheres; j < 0: wall −(j+1)
    Vec3 point;       // contact point
    Vec3 force;       // on sphere i
    Vec3 other;       // centre of j as seen from i (nearest periodic image); walls: the point
  };
  // Throws std::logic_error when the sphere pairs' forces were not kept (keep_contact_forces).
  std::vector<ContactView> contacts() const;
  // Whether force evaluations keep each touching sphere pair's force for contacts() (on by
  // default). It costs a store per touching pair each step (about 3 % of the dense bed's
  // step); a run that outputs contacts now and then turns it off and on again for the step
  // before each output. Checkpoints written while the last evaluation did not keep them mark
  // the forces as missing. Results do not depend on it.
  void keep_contact_forces(bool on) { keep_pair_f_ = on; }
  bool contact_forces_current() const { return pair_f_current_; }
  std::int64_t neighbour_rebuilds() const { return rebuilds_; }

  // --- checkpoint/restart ---------------------------------------------------------------
  // The complete dynamic state: bodies, spheres, walls, neighbour lists with contact history
  // and their reference positions, step counter, energy accumulators and a caller value (for
  // example an RNG state). Reading it into a system built with the same materials and
  // settings (checked by fingerprint; thread count and balance_threads excluded: they split
  // the work, not change a result; sort_every_rebuilds excluded: it changes only the order of
  // sums) continues bitwise identically when that matches too.
  void write_checkpoint(const std::string& path, std::uint64_t user_value = 0) const;
  std::uint64_t read_checkpoint(const std::string& path);
  std::uint64_t fingerprint() const;  // of materials, pair laws and settings

 private:
  struct PairHistory {
    int j;
    Vec3 xi;  // tangential displacement
    Vec3 mr;  // EPSD rolling spring torque
    double st = 0.0;  // tangential stiffness at the last step
    double kr = 0.0;  // rolling stiffness at the last step
  };
  // Constants of a pair that do not change while it stays in the list.
  struct PairConst {
    double r_star;  // R* = R_i R_j / (R_i + R_j)  (wall: R_i)
    double m_star;  // m* of the two bodies (wall: m_i)
    double kn;      // 2 E* √R*: S_n = kn √δ
    double gn;      // −2√(5/6) β √(kn m*): normal dashpot = gn δ^{1/4}
  };
  PairConst make_const(double r_star, double m_star, const PairLaw& law) const;
  struct PairOut {
    Vec3 f;  // force
    Vec3 t;  // torque
  };
  // A sphere–mesh contact: one per touched feature after duplicates and shadowed edges and
  // vertices are removed; its history follows it across triangles (matched by position).
  struct MeshContact {
    int mesh;
    int tri;
    Vec3 point;
    Vec3 bary;  // barycentric weights of the point on `tri`
    Vec3 force;  // on the sphere
    PairHistory h;
    Vec3 normal = Vec3::Zero();  // from the mesh to the sphere
    double stiffness = 0.0;      // tangent normal stiffness S_n at the current overlap
    double damping = 0.0;        // normal dashpot coefficient at the current overlap
    double tangent_stiffness = 0.0, tangent_damping = 0.0;  // while sticking, else zero
  };
  // A MeshContact as checkpoints hold it (format 2): the tangents after `stiffness` are outputs
  // of each step's force evaluation, so they are not stored and older files still read.
  struct StoredMeshContact {
    int mesh;
    int tri;
    Vec3 point;
    Vec3 bary;
    Vec3 force;
    PairHistory h;
    Vec3 normal;
    double stiffness;
  };
  struct MeshCandidate {
    int mesh;
    int tri;
  };
  void mesh_contacts_of(int i, double& diss, double& mwork, Vec3& f, Vec3& t, bool& too_deep);
  void find_mesh_candidates();

  void prepare();
  void check_time_step() const;
  void rebuild_neighbours();
  bool needs_rebuild() const;
  // With kick_h > 0 each body's half kick follows its gathered force in the same pass.
  void compute_forces(double kick_h = 0.0);
  void update_spheres_of(int b);
  void kick(double h);
  void drift(double h);
  // One body's half kick (bad: set when its velocity is out of bounds) and drift.
  void kick_body(int b, double h, double vmax2, int& bad);
  void drift_body(int b, double h);
  // The opening half kick and the drift in one pass over the bodies.
  void kick_and_drift(double h_kick, double h_drift);
  void check_state();
  template <bool kSphereSphere>
  [[gnu::always_inline]] inline void contact_kernel(const Vec3& n, double overlap, const PairConst& c,
                      double arm_i, double arm_j, const Vec3& vrel, const Vec3& w_i,
                      const Vec3& wu_i, const Vec3& w_j, const Vec3& wu_j,
                      double inertia_i, double inertia_j, const PairLaw& law,
                      PairHistory& h, double& diss, double& model_work, Vec3& f, Vec3& ti,
                      Vec3& tj) const;
  // A touching sphere pair listed for the law, and what the law gives sphere i.
  struct Touch {
    alignas(32) double d[4];  // x_i − x_j (nearest image) and |d|²: a row of the law's lanes
    double r_i, r_j;
    int p, i, j;
  };
  struct TouchOut {
    packed::P3 f, t;  // force and torque on i
    packed::P3 e;     // the energy dissipated and the stiffness-change work (packed::two)
    packed::P3 t_j;   // torque on j
  };
  static constexpr int kPairBlock = 128;  // spheres whose touching pairs are listed together
  template <bool kPeriodic, bool kFrozen>
  int list_touching(int ib, int ie, Touch* tl, int* rel, int& nr);
  // Up to four touching pairs with constant-torque rolling (tl[k[0..3]], n of them real, the
  // rest repeating the last): packed::cdt_sphere_pairs4, results to out[k].
  // A block's sums over its spheres' pairs (indexed by sphere), taken in list order: the list
  // is in sphere order, so a running sum, restarted without a branch where the sphere changes
  // and left in the sphere's place after each pair (the last one stays).
  struct BlockSums {
    packed::P3 *f, *t, *e;  // sphere first + b at b
    const double* release;  // the energy of the springs of pairs that opened, per sphere
    int first;
    bool keep_f;  // the pairs' forces kept for contacts() (keep_contact_forces)
    packed::P3 acc_f = packed::zero(), acc_t = packed::zero(), acc_e = packed::zero();
    int prev = -1;
    [[gnu::always_inline]] void add(int i, packed::P3 fi, packed::P3 ti, packed::P3 ei) {
      const int b = i - first;
      const bool same = b == prev;
      prev = b;
      acc_f = packed::keep_if(acc_f, same) + fi;
      acc_t = packed::keep_if(acc_t, same) + ti;
      acc_e = (packed::keep_if(acc_e, same) + packed::keep_if(packed::two(release[b], 0.0), !same)) + ei;
      f[b] = acc_f;
      t[b] = acc_t;
      e[b] = acc_e;
    }
  };
  // With sums, results go to them (lanes in list order), else to out[k].
  void sphere_pairs_cdt4(const Touch* tl, const int* k, int n, const PairLaw* const* law,
                         TouchOut* out, BlockSums* sums, int& deep);
  void sphere_pair_general(const Touch& t, const PairLaw& law, TouchOut& o, int& deep);
  double plane_drift() const;
  static void release_history(PairHistory& h, double& diss);
  [[noreturn]] void report_deep_overlap() const;

  MaterialTable materials_;
  Settings settings_;
  bool prepared_ = false;
  std::int64_t step_ = 0;
  std::int64_t rebuilds_ = 0;
  double skin_ = 0.0;

  // bodies
  // A lone sphere's position, velocity and angular velocity are its sphere's (s_x_, s_v_, s_w_):
  // the step's passes over the bodies write only those, and b_x_, b_v_, b_w_ of lone spheres are
  // copies brought up to date on demand (sync_lone_bodies, before anything reads or sets them;
  // so the const accessors may write them: one thread at a time, as for the rest of the class).
  mutable std::vector<Vec3> b_x_, b_v_, b_w_;
  mutable bool lone_stale_ = false;
  void sync_lone_bodies() const {
    if (lone_stale_) copy_lone_bodies();
  }
  void copy_lone_bodies() const;
  std::vector<Vec3> b_l_, b_f_, b_t_, b_fext_, b_text_;
  std::vector<Quat> b_q_;
  std::vector<double> b_mass_, b_inv_mass_;
  std::vector<Vec3> b_inertia_, b_inv_inertia_;  // principal (body frame)
  std::vector<int> b_first_, b_nsph_;
  std::vector<std::uint8_t> b_clump_;
  std::vector<std::uint8_t> b_frozen_;
  std::vector<int> b_id_;
  std::vector<Eigen::Vector3i> b_image_;  // periodic wraps per axis

  // spheres
  std::vector<Vec3> s_x_, s_v_, s_w_, s_wu_, s_f_, s_t_, s_offset_, s_xref_;  // s_wu_: ω/|ω|
  std::vector<double> s_r_, s_mass_, s_inertia_;
  std::vector<double> s_diss_;   // energy dissipated by contacts this sphere owns (as i)
  std::vector<double> s_model_;  // stiffness-change work of those contacts
  std::vector<int> s_mat_, s_body_;
  std::vector<std::uint8_t> s_frozen_;  // of the sphere's body

  std::vector<Plane> planes_;

  // neighbour list: pairs (i < j) grouped by i; wall candidates grouped by sphere
  std::vector<int> pair_first_;
  std::vector<int> pair_j_;                   // partner of each pair (contiguous for the scan)
  std::vector<std::uint8_t> pair_active_;     // touching at the last force evaluation
  std::vector<std::uint8_t> wall_active_;
  // A sphere pair's history, split so that the constant-torque path streams 32 bytes a pair:
  // the tangential spring (ξ, S_t) apart from the EPSD rolling spring (M_r, k_r); j is pair_j_.
  struct PairTangential {
    Vec3 xi = Vec3::Zero();
    double st = 0.0;
  };
  struct PairRolling {
    Vec3 mr = Vec3::Zero();
    double kr = 0.0;
  };
  std::vector<PairTangential> pair_tan_;
  std::vector<PairRolling> pair_roll_;
  // The previous lists' buffers, reused by the next rebuild.
  std::vector<int> spare_j_;
  std::vector<PairTangential> spare_tan_;
  std::vector<PairRolling> spare_roll_;
  std::vector<Vec3> spare_f_;
  PairHistory pair_history(std::size_t p) const {
    return PairHistory{pair_j_[p], pair_tan_[p].xi, pair_roll_[p].mr, pair_tan_[p].st, pair_roll_[p].kr};
  }
  void set_pair_history(std::size_t p, const PairHistory& h) {
    pair_tan_[p] = {h.xi, h.st};
    pair_roll_[p] = {h.mr, h.kr};
  }
  void set_pairs(const std::vector<PairHistory>& h);  // pair_j_, pair_tan_, pair_roll_ from h
  std::vector<PairHistory> pairs() const;             // the other way (checkpoints)
  void release_pair(std::size_t p, double& diss);     // release_history of a sphere pair
  std::vector<PairConst> pair_const_, wall_const_;
  // What each pair gives its second sphere j (−f and j's torque). Most spheres take it as a
  // running sum, j_sum_[j], in pair order (the order the pass meets them): every pair of such a
  // sphere is met by the thread that owns it (its first sphere is in the same chunk). A sphere
  // with a pair whose first sphere lies in an earlier chunk (s_defer_) gets its shares in slots
  // instead, grouped by j: pair p writes slot pair_slot_[p]; sphere j owns the slots
  // second_first_[j] .. second_first_[j+1], summed in slot order (pair order) after the pass.
  // Slots of open pairs are zero; a sum is zero between steps. The same sums whatever the split.
  std::vector<PairOut> j_share_;
  std::vector<PairOut> j_sum_;
  std::vector<std::uint8_t> s_defer_;
  bool any_defer_ = false;  // some sphere takes its shares through slots
  std::vector<int> pair_slot_;
  std::vector<int> second_first_;
  // The force on i of each touching pair, as last evaluated (contacts() gives it out), kept
  // while keep_pair_f_; pair_f_current_: the last evaluation kept them (or a checkpoint held them).
  std::vector<Vec3> pair_f_;
  bool keep_pair_f_ = true, pair_f_current_ = true;
  [[gnu::always_inline]] void share_with_j(int p, int j, packed::P3 f, packed::P3 t_j, bool keep_f) {
    if (keep_f) packed::store(pair_f_[p], f);
    if (s_defer_[j]) {
      PairOut& slot = j_share_[pair_slot_[p]];
      packed::store(slot.f, -f);
      packed::store(slot.t, t_j);
    } else {  // 0 − f for the first pair, as the slots' sum gives
      PairOut& sum = j_sum_[j];
      packed::store(sum.f, packed::load(sum.f) - f);
      packed::store(sum.t, packed::load(sum.t) + t_j);
    }
  }
  void mark_deferred();  // s_defer_ for the pass's chunks (sphere_bounds_), then s_early_ and late_
  void mark_deferred_spheres();
  // Lone spheres that close their step (body force, closing kick) in the pass over the pairs, as
  // soon as their last share is in; the other bodies (clumps, deferred spheres) in late_, closed
  // in the pass after it.
  std::vector<std::uint8_t> s_early_;
  std::vector<int> late_;
  // The lone spheres ib..ie (those marked in `early`, or all where it is null) close their step:
  // each body's force (its weight, or weight and load, plus the sphere's own force and its shares
  // as j) and the closing half kick.
  void close_lone(int ib, int ie, const std::uint8_t* early, const Vec3& g, double kick_h, double vmax2, int& bad) {
    const int* const __restrict__ sbody = s_body_.data();
    PairOut* const __restrict__ jsum = j_sum_.data();
    const std::uint8_t* const __restrict__ bfrozen = b_frozen_.data();
    const double* const __restrict__ bmass = b_mass_.data();
    const Vec3* const __restrict__ bfext = b_fext_.data();
    const Vec3* const __restrict__ btext = b_text_.data();
    const Vec3* const __restrict__ bweight = b_weight_.data();
    Vec3* const __restrict__ sf = s_f_.data();
    Vec3* const __restrict__ st = s_t_.data();
    Vec3* const __restrict__ bf = b_f_.data();
    Vec3* const __restrict__ bt = b_t_.data();
    Vec3* const __restrict__ sv = s_v_.data();
    Vec3* const __restrict__ sw = s_w_.data();
    Vec3* const __restrict__ bl = b_l_.data();
    const double* const __restrict__ binv_mass = b_inv_mass_.data();
    const double* const __restrict__ binv_i0 = b_inv_i0_.data();
    const bool any_ext = any_external_, kick = kick_h > 0.0;
    for (int s = ib; s < ie; ++s) {
      if (early && !early[s]) continue;
      const int b = sbody[s];
      PairOut& js = jsum[s];
      if (bfrozen[b]) {  // it keeps the forces of its last free step (its first half-kick when thawed)
        js = PairOut{Vec3::Zero(), Vec3::Zero()};
        continue;
      }
      // Where no load was ever set, the weight alone (m g rounded, as m g + 0 gives).
      Vec3 fb = any_ext ? Vec3(bmass[b] * g + bfext[b]) : bweight[b];
      Vec3 tb = any_ext ? btext[b] : Vec3::Zero();
      Vec3 f, t;
      packed::store(f, packed::load(sf[s]) + packed::load(js.f));
      packed::store(t, packed::load(st[s]) + packed::load(js.t));
      js = PairOut{Vec3::Zero(), Vec3::Zero()};
      sf[s] = f;
      st[s] = t;
      fb += f;
      tb += t;
      bf[b] = fb;
      bt[b] = tb;
      if (!kick) continue;
      // kick_body of a lone sphere, written out (the opening kick in kick_and_drift is its twin).
      const Vec3 v = sv[s] + (kick_h * binv_mass[b]) * fb;
      const Vec3 l = bl[b] + kick_h * tb;
      const Vec3 w = binv_i0[b] * l;
      bl[b] = l;
      sv[s] = v;
      sw[s] = w;
      if (!(v.squaredNorm() <= vmax2) || !w.allFinite()) bad = 1;
    }
  }
  // Derived from the lists above (not in checkpoints): the sphere i of each pair, so that the
  // force loop runs over pairs without a loop per sphere (whose varying length the processor
  // mispredicts).
  std::vector<int> pair_i_;
  void index_owners();
  void find_sphere_material();  // sphere_material_
  int sphere_material_ = -1;  // the material of every sphere, if they share one (index_owners)
  std::vector<int> wall_first_;
  std::vector<PairHistory> walls_;  // j = wall index
  std::vector<PairOut> wall_out_;
  std::vector<Vec3> plane_ref_;  // plane points at the last rebuild
  struct SupportState {
    std::uint64_t on = 0;  // (eight bytes: the state is written to checkpoints as it lies)
    PlaneSupport p;
    double preload = 0.0, u = 0.0, v = 0.0, a = 0.0;  // load held at engagement; motion along the normal
  };
  std::vector<SupportState> plane_support_;  // per plane
  void move_supports_half(double h);          // v += h a, and the planes' velocities
  void accelerate_supports(double h);         // a from the new load, v to the step's end (implicit in c)
  std::vector<TriangleMesh> meshes_;
  std::vector<Vec3> mesh_velocity_;                 // rigid translation per mesh
  struct MeshSpin {
    bool on = false;
    Vec3 omega = Vec3::Zero(), centre = Vec3::Zero();  // centre at t0
    double t0 = 0.0;
    std::vector<Vec3> x0;  // vertices at t0
  };
  std::vector<MeshSpin> mesh_spin_;  // rigid rotation per mesh
  void place_spinning_mesh(int mesh, double t);
  std::vector<std::vector<Vec3>> mesh_ref_;         // vertices at the last rebuild
  std::vector<std::vector<Vec3>> mesh_vertex_forces_;
  std::vector<int> mesh_cand_first_;
  std::vector<MeshCandidate> mesh_cand_;
  std::vector<std::vector<MeshContact>> mesh_contacts_;  // per sphere
  // The spheres with mesh contacts, in order, as the last force computation left them (valid
  // until the contacts change otherwise: a restore, a renumbering, new spheres), so that
  // mesh_loads does not visit every sphere.
  std::vector<int> mesh_touching_;
  bool mesh_touching_valid_ = false;
  double external_work_ = 0.0;
  bool any_external_ = false;  // a body has had an external load (its work is then summed)
  // Derived from b_mass_, the gravity and b_inv_inertia_ (refresh_body_consts): stale after
  // anything that sets or reorders bodies.
  std::vector<Vec3> b_weight_;
  std::vector<double> b_inv_i0_;
  Vec3 weight_g_ = Vec3::Zero();
  bool body_consts_stale_ = true;
  void refresh_body_consts();
  // Thread chunks of equal work (parallel_bounds): frozen stones are cheap, and a heap rained in
  // layers holds them at the low indices, so an even split leaves one thread idle. Recomputed
  // at every rebuild and when a body freezes or thaws; they never change a result. The pair pass
  // (sphere_bounds_), the bodies closed after it (body_bounds_, over late_), and the opening kick
  // and drift (motion_bounds_, the pair pass's chunks in bodies).
  std::vector<int> sphere_bounds_, body_bounds_, motion_bounds_;
  // Their passes timed: the next split gives a chunk that ran slower per unit of work less of it
  // (a core slowed by another load, or work the estimates miss).
  ChunkClock pair_clock_, gather_clock_;
  bool bounds_stale_ = true;
  // Whether the step's drift moved a sphere more than half the skin from where the lists were
  // built (needs_rebuild's test, made as it moved them); −1: not tested, needs_rebuild tests all.
  int drift_moved_ = -1;
  bool any_frozen_ = true;  // some sphere is frozen (refreshed with the bounds)
  void balance_threads();
  void update_unit_omega(int s) {
    const double w2 = s_w_[s].squaredNorm();
    s_wu_[s] = w2 > 0.0 ? Vec3(s_w_[s] / std::sqrt(w2)) : Vec3::Zero();
  }
  int nmat_ = 0;
  bool periodic_[3] = {false, false, false};
  bool any_periodic_ = false;
  Vec3 period_lo_ = Vec3::Zero(), period_len_ = Vec3::Zero();
  // The nearest periodic image of a separation. Separations within 1.5 periods (all of them:
  // bodies are wrapped into the period) take one branch per axis, not a division and a rounding.
  Vec3 min_image(Vec3 d) const {
    for (int a = 0; a < 3; ++a)
      if (periodic_[a]) {
        const double L = period_len_[a];
        if (d[a] > 0.5 * L) d[a] -= d[a] < 1.5 * L ? L : L * std::nearbyint(d[a] / L);
        else if (d[a] < -0.5 * L) d[a] += d[a] > -1.5 * L ? L : -L * std::nearbyint(d[a] / L);
      }
    return d;
  }
  void wrap_bodies();
};

}  // namespace bedtwin::dem
