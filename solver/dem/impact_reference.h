#pragma once
// Reference solution of an oblique impact under the contact law of contact_law.h: Hertz normal
// force, Mindlin no-slip tangential spring S_t = 8 G* √(R* δ) on the accumulated tangential
// displacement ξ, Coulomb limit μ F_n; elastic, or with EDEM's restitution damping (below). It
// serves Chung & Ooi (2011) tests 4–8 (oblique and spinning impacts, sphere–plane and
// sphere–sphere) and their damped variants.
//
// The motion is planar: normal z (from body 2 to body 1), tangent x, spins about y. The state is
// the overlap δ and its rate, the tangential history ξ and the bodies' x velocities and spins
// (elastic case):
//   m* δ̈ = −F_n(δ),  1/m* = 1/m₁ + 1/m₂;  F_t = −S_t ξ on body 1 (−F_t on body 2), torques −a_i F_t
// about y, where a_i is the lever arm of body i: its radius (rigid-body theory, Maw, Barber &
// Fawcett 1976) or its radius less half the overlap (the contact point at the middle of the
// overlap, as the DEM and LIGGGHTS place it). The slip of the contact point is
// v_t = v₁ − a₁ ω₁ − v₂ − a₂ ω₂, and ξ̇ = v_t while the contact sticks. Because
// F_n/S_t = δ E*/(6 G*) for Hertz–Mindlin, the Coulomb limit |S_t ξ| ≤ μ F_n is the cone
// |ξ| ≤ c δ, c = μ E*/(6 G*): while sliding in direction s the history sits on the cone
// (ξ = s c δ) and F_t = −s μ F_n; it sticks again once s v_t < c δ̇. The equations are solved in
// continuous time by classical Runge–Kutta of order 4 with the stick/slip switches and the
// separation located by bisection, independently of the DEM's time stepping, its bodies and its
// contact bookkeeping.
//
// With damping (β < 0, EDEM's restitution damping) the normal force gains the dashpot
// γ_n δ̇, γ_n = −2√(5/6) β √(S_n m*), S_n = 2 E* √(R* δ), and the tangential force the dashpot
// −γ_t v_t, γ_t = γ_n √(S_t/S_n), as in contact_law.h. F_n may turn attractive near the end of
// the contact; the Coulomb limit is μ max(F_n, 0). These are the DEM step's rules in the limit
// of small steps (the step's own terms, S_t v_t dt against γ_t v_t, are about 0.4 % at 2 000
// steps a contact):
//  - the contact sticks while the trial force |S_t ξ + γ_t v_t| is within the limit;
//  - reaching it, it slides: the spring alone carries the limit (ξ = s μ F_n⁺/S_t), the dashpot
//    is off;
//  - it sticks again, with that history, once the slip runs back (s v_t < 0) while the limit is
//    open (its force then drops by γ_t |v_t|). Where the limit closes faster than a sticking
//    force can follow, stick and slip alternate ever faster; the reference follows up to
//    100 000 switches and reports failure beyond. Such a run is not decided to the last
//    digits: cutting it earlier (`stick_margin` 1e-9: sticking only once γ_t |v_t| exceeds
//    1e-9 of the limit) moves test 4's spin at 25° by 5e-4 of the impact speed, and changes
//    nothing where there is no such run. The sweeps solve each impact both ways and leave the
//    impacts that differ unchecked;
//  - while sliding, the damped history is not integrated: it is set from the state at the
//    switches;
//  - at first touch the trial force and the limit both grow as δ^{1/4}: the contact slides at
//    once when |v_t| √(S_t/S_n) > μ v_n.
namespace bedtwin::dem {

struct ImpactBody {
  double inverse_mass = 0.0;     // 1/m, 1/kg (0: a rigid plane)
  double inverse_inertia = 0.0;  // 1/I about y, 1/(kg m²) (0: does not turn)
  double radius = 0.0;           // m (lever arm of the tangential force)
  double v = 0.0;                // velocity along x at first touch, m/s
  double w = 0.0;                // angular velocity about y at first touch, rad/s
};

struct ObliqueImpact {
  double e_star = 0.0;  // effective Young's modulus E*, Pa
  double g_star = 0.0;  // effective shear modulus G* (S_t = 8 G* √(R* δ)), Pa
  double r_star = 0.0;  // effective radius R*, m
  double mu = 0.0;      // sliding friction
  ImpactBody a, b;      // body 1 (above) and body 2 (below)
  double vn = 0.0;      // approach speed at first touch, m/s (> 0)
  bool arm_at_mid_overlap = false;  // lever arms R − δ/2 instead of R
  double beta = 0.0;    // EDEM damping β = ln e/√(ln²e + π²) (≤ 0); 0: elastic
  double stick_margin = 0.0;  // damped: a slide sticks again only once γ_t |v_t| > this × limit

  double normal_mass() const { return 1.0 / (a.inverse_mass + b.inverse_mass); }
  double slip() const { return a.v - a.radius * a.w - b.v - b.radius * b.w; }  // at first touch
};

struct ImpactOutcome {
  double vn_after = 0.0;            // separation speed, m/s (= vn: elastic)
  double vt_after = 0.0;            // slip velocity of the contact point at separation, m/s
  ImpactBody a, b;                  // the bodies' velocities and spins at separation
  double normal_impulse = 0.0;      // ∫ F_n dt, N s
  double compressive_impulse = 0.0; // ∫ max(F_n, 0) dt, N s (= normal_impulse when elastic)
  double tangential_impulse = 0.0;  // ∫ F_t dt on body 1 along x, N s
  double duration = 0.0;            // contact time, s
  double peak_tangential_force = 0.0;  // largest |F_t| during the contact, N
  int switches = 0;                 // stick ↔ slip transitions after the first touch
  bool slid = false;                // the contact slid at some time
  bool stuck = false;               // the contact stuck at some time
  bool slid_at_touch = false;       // it slid from first touch
};

// `steps` is the number of Runge–Kutta steps per Hertz contact time.
ImpactOutcome solve_oblique_impact(const ObliqueImpact& impact, int steps = 20000);

}  // namespace bedtwin::dem
