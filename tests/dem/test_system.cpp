// System-level behaviour: determinism, refusal of unsafe settings, blow-up diagnostics,
// clump self-contact exclusion and contact history across neighbour-list rebuilds.
#include <gtest/gtest.h>

#include <fstream>
#include <map>

#include "solver/dem/generate.h"
#include "solver/dem/system.h"

using namespace bedtwin::dem;

namespace {
MaterialTable granite(double E = 5e8) {
  PairProperties p;
  p.restitution = 0.6;
  p.sliding_friction = 0.861;
  p.rolling_friction = 0.03;
  MaterialTable t;
  t.set_default_pair(p);
  t.add({"granite", E, 0.25, 2700});
  return t;
}

Settings pile_settings(int threads) {
  Settings s;
  s.dt = 1e-5;
  s.threads = threads;
  s.sort_every_rebuilds = 4;  // exercise renumbering too
  return s;
}

DemSystem pile(int threads, bool clumps, bool balance = true) {
  Settings s = pile_settings(threads);
  s.balance_threads = balance;
  DemSystem sys(granite(), s);
  sys.add_plane(Vec3::Zero(), Vec3(0, 0, 1), 0);
  sys.add_plane(Vec3::Zero(), Vec3(1, 0, 0), 0);
  sys.add_plane(Vec3(0.1, 0, 0), Vec3(-1, 0, 0), 0);
  static const ClumpShape stone = make_clump_shape(
      "stone", {Vec3(0, 0, 0), Vec3(0.006, 0.002, 0), Vec3(-0.003, 0.005, 0.004)}, {0.005, 0.004, 0.0035});
  std::vector<PackItem> items;
  for (int k = 0; k < 300; ++k) items.push_back({clumps && k % 2 ? &stone : nullptr, 0.004, 0});
  Rng rng(99);
  PackRequest req;
  req.lo = Vec3(0, 0, 0);
  req.hi = Vec3(0.1, 0.1, 0.15);
  random_pack(sys, items, req, rng);
  return sys;
}
}  // namespace

// Two and three threads: the chunks meet inside the pile, so pairs whose spheres lie in two
// chunks give their shares through slots, the others as running sums; the same bits either way,
// bodies and every contact's force.
TEST(DemSystem, BitwiseIdenticalForOneAndTwoThreads) {
  for (bool clumps : {false, true}) {
    DemSystem a = pile(1, clumps);
    a.run(30000);  // into a heap
    const auto ca = a.contacts();
    ASSERT_GT(ca.size(), 50u);
    // The contacts' forces are the ones the spheres felt: each sphere's force is the sum over
    // its contacts (on i, minus on j), to round-off.
    std::vector<Vec3> sum(static_cast<std::size_t>(a.sphere_count()), Vec3::Zero());
    for (const auto& c : ca) {
      sum[static_cast<std::size_t>(c.i)] += c.force;
      if (c.j >= 0) sum[static_cast<std::size_t>(c.j)] -= c.force;
    }
    for (int s = 0; s < a.sphere_count(); ++s)
      ASSERT_LT((sum[static_cast<std::size_t>(s)] - a.sphere_force(s)).norm(), 1e-9 * (1.0 + a.sphere_force(s).norm())) << "sphere " << s;
    for (int threads : {2, 3}) {
      DemSystem b = pile(threads, clumps);
      b.run(30000);
      ASSERT_EQ(a.body_count(), b.body_count());
      for (int k = 0; k < a.body_count(); ++k) {
        ASSERT_EQ(a.body_position(k), b.body_position(k)) << "body " << k << ", threads " << threads;
        ASSERT_EQ(a.body_velocity(k), b.body_velocity(k)) << "body " << k << ", threads " << threads;
        ASSERT_EQ(a.body_angular_momentum(k), b.body_angular_momentum(k)) << "body " << k << ", threads " << threads;
      }
      EXPECT_EQ(a.energy().dissipated, b.energy().dissipated);
      const auto cb = b.contacts();
      ASSERT_EQ(ca.size(), cb.size());
      for (std::size_t c = 0; c < ca.size(); ++c) {
        ASSERT_EQ(ca[c].i, cb[c].i);
        ASSERT_EQ(ca[c].j, cb[c].j);
        ASSERT_EQ(ca[c].force, cb[c].force) << "contact " << c << ", threads " << threads;
      }
    }
    EXPECT_GT(a.neighbour_rebuilds(), 1);
  }
}

// The sphere pairs' forces kept only for the steps whose contacts are read: the state does
// not depend on it, contacts() refuses to give forces that were not kept, and a checkpoint
// written then marks them as missing, so a restart does not give them out either.
TEST(DemSystem, ContactForcesKeptOnlyWhenAsked) {
  DemSystem a = pile(1, false);
  a.run(24000);
  DemSystem b = pile(1, false);
  b.keep_contact_forces(false);
  b.run(23999);
  EXPECT_FALSE(b.contact_forces_current());
  EXPECT_THROW(b.contacts(), std::logic_error);
  const std::string path = ::testing::TempDir() + "/bedtwin-no-forces.ckpt";
  b.write_checkpoint(path);
  DemSystem c = pile(1, false);
  c.read_checkpoint(path);
  EXPECT_FALSE(c.contact_forces_current());
  EXPECT_THROW(c.contacts(), std::logic_error);
  b.keep_contact_forces(true);
  b.step();
  c.step();
  EXPECT_TRUE(b.contact_forces_current());
  const auto ca = a.contacts();
  ASSERT_GT(ca.size(), 50u);
  for (const DemSystem* x : {&b, &c}) {
    for (int k = 0; k < a.body_count(); ++k) {
      ASSERT_EQ(a.body_position(k), x->body_position(k)) << "body " << k;
      ASSERT_EQ(a.body_velocity(k), x->body_velocity(k)) << "body " << k;
    }
    const auto cx = x->contacts();
    ASSERT_EQ(ca.size(), cx.size());
    for (std::size_t k = 0; k < ca.size(); ++k) {
      ASSERT_EQ(ca[k].j, cx[k].j);
      ASSERT_EQ(ca[k].force, cx[k].force) << "contact " << k;
    }
  }
  // Kept at the last step: a checkpoint holds them and a restart gives them out.
  a.write_checkpoint(path);
  DemSystem d = pile(1, false);
  d.read_checkpoint(path);
  EXPECT_TRUE(d.contact_forces_current());
  const auto cd = d.contacts();
  ASSERT_EQ(ca.size(), cd.size());
  for (std::size_t k = 0; k < ca.size(); ++k) ASSERT_EQ(ca[k].force, cd[k].force) << "contact " << k;
  // Renumbered (a rebuild in a new order), the pairs' last forces go with them: each body's
  // sum over its sphere pairs is the same.
  const auto pair_forces = [](const DemSystem& x) {
    std::map<int, Vec3> on;
    for (const auto& c : x.contacts())
      if (c.j >= 0) {
        on.try_emplace(x.body_id(x.sphere_body(c.i)), Vec3::Zero()).first->second += c.force;
        on.try_emplace(x.body_id(x.sphere_body(c.j)), Vec3::Zero()).first->second -= c.force;
      }
    return on;
  };
  const auto f_before = pair_forces(a);
  a.sort_spatially();
  const auto f_after = pair_forces(a);
  ASSERT_GT(f_before.size(), 30u);
  ASSERT_EQ(f_before.size(), f_after.size());
  for (const auto& [id, f] : f_before) {
    ASSERT_TRUE(f_after.count(id)) << "body id " << id;
    EXPECT_LT((f - f_after.at(id)).norm(), 1e-9 * (1.0 + f.norm())) << "body id " << id;
  }
}

// With frozen bodies the two threads get chunks of equal work, not equal length (Settings::
// balance_threads); the result is the same to the bit as with one thread and with equal-length
// chunks, through rebuilds and renumbering.
TEST(DemSystem, ThreadChunksOfEqualWorkChangeNoResult) {
  auto run = [](int threads, bool balance) {
    DemSystem sys = pile(threads, true, balance);
    sys.run(1500);
    for (int b = 0; b < sys.body_count() / 2; ++b) sys.set_body_frozen(b, true);
    sys.run(1500);
    return sys;
  };
  const DemSystem one = run(1, true), two = run(2, true), even = run(2, false);
  ASSERT_GT(one.frozen_count(), 0);
  for (const DemSystem* x : {&two, &even}) {
    ASSERT_EQ(one.body_count(), x->body_count());
    for (int k = 0; k < one.body_count(); ++k) {
      ASSERT_EQ(one.body_position(k), x->body_position(k)) << "body " << k;
      ASSERT_EQ(one.body_velocity(k), x->body_velocity(k)) << "body " << k;
      ASSERT_EQ(one.body_angular_momentum(k), x->body_angular_momentum(k)) << "body " << k;
    }
    EXPECT_EQ(one.energy().dissipated, x->energy().dissipated);
  }
}

// The Verlet list holds every pair of spheres of two bodies within their radii plus the skin,
// each once, and nothing else: counted against all pairs, in a box and in a periodic slice
// (the two ways the cells are visited), with clumps and spheres of several sizes.
TEST(DemSystem, NeighbourListHoldsExactlyThePairsWithinReach) {
  for (bool periodic : {false, true}) {
    Settings s = pile_settings(1);
    s.skin = 0.0015;
    DemSystem sys(granite(), s);
    if (periodic) sys.set_periodic(0, 0.0, 0.1);
    static const ClumpShape stone = make_clump_shape(
        "stone", {Vec3(0, 0, 0), Vec3(0.006, 0.002, 0), Vec3(-0.003, 0.005, 0.004)}, {0.005, 0.004, 0.0035});
    std::vector<PackItem> items;
    for (int k = 0; k < 600; ++k) items.push_back({k % 3 == 0 ? &stone : nullptr, 0.002 + 0.0005 * (k % 7), 0});
    Rng rng(7);
    PackRequest req;
    req.lo = Vec3(0, 0, 0);
    req.hi = Vec3(0.1, 0.06, 0.08);
    random_pack(sys, items, req, rng);
    sys.run(300);  // into contact under gravity (no walls: they fall freely together)
    sys.sort_spatially();  // ends with a rebuild at the present positions
    std::size_t expected = 0;
    for (int i = 0; i < sys.sphere_count(); ++i)
      for (int j = i + 1; j < sys.sphere_count(); ++j) {
        if (sys.sphere_body(i) == sys.sphere_body(j)) continue;
        Vec3 d = sys.sphere_position(i) - sys.sphere_position(j);
        if (periodic) d.x() -= 0.1 * std::round(d.x() / 0.1);
        const double reach = sys.sphere_radius(i) + sys.sphere_radius(j) + 0.0015;
        if (d.norm() < reach) ++expected;
      }
    ASSERT_GT(expected, 300u);
    EXPECT_EQ(sys.contact_stats().neighbour_pairs, expected) << (periodic ? "periodic" : "box");
  }
}

TEST(DemSystem, RefusesTimeStepAboveRayleighFraction) {
  Settings s;
  s.dt = 1e-3;
  DemSystem sys(granite(), s);
  sys.add_sphere(Vec3::Zero(), 0.01, 0);
  try {
    sys.step();
    FAIL() << "expected refusal";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("Rayleigh"), std::string::npos) << e.what();
  }
  EXPECT_GT(sys.rayleigh_time_step(), 0.0);
}

TEST(DemSystem, BlowUpNamesTheBody) {
  Settings s;
  s.dt = 1e-6;
  s.max_velocity = 5.0;
  DemSystem sys(granite(), s);
  sys.add_sphere(Vec3(0, 0, 1), 0.01, 0);
  sys.add_sphere(Vec3(0.5, 0, 1), 0.01, 0, Vec3(10, 0, 0));
  try {
    sys.step();
    FAIL() << "expected a blow-up error";
  } catch (const BlowUpError& e) {
    EXPECT_NE(std::string(e.what()).find("body 1"), std::string::npos) << e.what();
  }
}

TEST(DemSystem, DeepOverlapStopsTheRunNamingBothSpheres) {
  Settings s;
  s.dt = 1e-6;
  DemSystem sys(granite(), s);
  sys.add_sphere(Vec3(0, 0, 0), 0.01, 0);
  sys.add_sphere(Vec3(0.01, 0, 0), 0.01, 0);
  try {
    sys.step();
    FAIL() << "expected a blow-up error";
  } catch (const BlowUpError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("sphere 0"), std::string::npos) << m;
    EXPECT_NE(m.find("sphere 1"), std::string::npos) << m;
  }
}

TEST(DemSystem, SpheresOfOneClumpNeverTouch) {
  Settings s;
  s.gravity = Vec3::Zero();
  DemSystem sys(granite(), s);
  const ClumpShape c = make_clump_shape("pair", {Vec3(0, 0, 0), Vec3(0.01, 0, 0)}, {0.01, 0.01});
  sys.add_clump(c, 0, Vec3::Zero());
  sys.run(10);
  EXPECT_EQ(sys.contact_stats().sphere_sphere, 0u);
  EXPECT_EQ(sys.body_velocity(0), Vec3::Zero());
}

TEST(DemSystem, ClumpMassUsesTheUnionNotTheSum) {
  Settings s;
  DemSystem sys(granite(), s);
  const ClumpShape c = make_clump_shape("pair", {Vec3(0, 0, 0), Vec3(0.01, 0, 0)}, {0.01, 0.01});
  const int b = sys.add_clump(c, 0, Vec3::Zero());
  // Two spheres r = 1 cm, 1 cm apart: the lens π(4r+d)(2r−d)²/12 is counted once.
  const double r = 0.01, d = 0.01;
  const double union_volume = 2 * 4.0 / 3.0 * M_PI * r * r * r - M_PI * (4 * r + d) * (2 * r - d) * (2 * r - d) / 12;
  EXPECT_NEAR(sys.body_mass(b), 2700 * union_volume, 2e-3 * 2700 * union_volume);
}

TEST(DemSystem, TangentialHistorySurvivesNeighbourRebuilds) {
  // A sphere held by static friction on a slope stays put even though its neighbour lists are
  // rebuilt (forced by a tiny skin and a moving neighbour): history is carried over.
  PairProperties p;
  p.restitution = 0.3;
  p.sliding_friction = 0.6;
  p.rolling_friction = 0.2;
  MaterialTable t;
  t.set_default_pair(p);
  t.add({"granite", 1e8, 0.25, 2700});
  Settings s;
  s.dt = 2e-6;
  s.skin = 1e-5;
  const double th = 0.3;  // tan 0.3 = 0.31 < 0.6
  s.gravity = Vec3(9.81 * std::sin(th), 0, -9.81 * std::cos(th));
  DemSystem sys(t, s);
  sys.add_plane(Vec3::Zero(), Vec3(0, 0, 1), 0);
  const ClumpShape block = make_clump_shape(
      "block", {Vec3(-0.01, -0.01, 0), Vec3(0.01, -0.01, 0), Vec3(-0.01, 0.01, 0), Vec3(0.01, 0.01, 0)},
      {0.01, 0.01, 0.01, 0.01});
  sys.add_clump(block, 0, Vec3(0, 0, 0.01 - 1e-6));
  sys.add_sphere(Vec3(0, 0.5, 0.5), 0.01, 0);  // falls freely: forces rebuilds
  sys.run(20000);
  const double x0 = sys.body_position(0).x();
  sys.run(50000);
  EXPECT_GT(sys.neighbour_rebuilds(), 5);
  EXPECT_NEAR(sys.body_position(0).x(), x0, 1e-6);
}

TEST(DemSystem, RestartFromCheckpointIsBitwiseIdentical) {
  const std::string path = ::testing::TempDir() + "/bedtwin-restart.ckpt";
  for (bool clumps : {false, true}) {
    DemSystem full = pile(2, clumps);
    full.run(2500);
    DemSystem first = pile(1, clumps);
    first.run(1200);
    first.write_checkpoint(path, 42);
    DemSystem resumed(granite(), pile_settings(2));
    EXPECT_EQ(resumed.read_checkpoint(path), 42u);
    EXPECT_EQ(resumed.step_count(), 1200);
    resumed.run(1300);
    ASSERT_EQ(resumed.body_count(), full.body_count());
    for (int k = 0; k < full.body_count(); ++k) {
      ASSERT_EQ(resumed.body_position(k), full.body_position(k)) << "body " << k;
      ASSERT_EQ(resumed.body_angular_momentum(k), full.body_angular_momentum(k)) << "body " << k;
      ASSERT_EQ(resumed.body_orientation(k).coeffs(), full.body_orientation(k).coeffs()) << "body " << k;
    }
    EXPECT_EQ(resumed.energy().dissipated, full.energy().dissipated);
    EXPECT_EQ(resumed.neighbour_rebuilds(), full.neighbour_rebuilds());
  }
}

TEST(DemSystem, CheckpointRefusesOtherSettingsAndDamagedFiles) {
  const std::string path = ::testing::TempDir() + "/bedtwin-refuse.ckpt";
  DemSystem a = pile(1, false);
  a.run(10);
  a.write_checkpoint(path);
  Settings s;
  s.dt = 2e-5;  // differs
  DemSystem b(granite(), s);
  EXPECT_THROW(b.read_checkpoint(path), std::runtime_error);
  // Truncate: refused with a message naming the file.
  std::string data;
  {
    std::ifstream in(path, std::ios::binary);
    data.assign(std::istreambuf_iterator<char>(in), {});
  }
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(data.data(), static_cast<std::streamsize>(data.size() / 2));
  }
  DemSystem c(granite(), pile_settings(1));
  try {
    c.read_checkpoint(path);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

TEST(DemSystem, SpatialSortKeepsBodiesAndContacts) {
  // Renumbering changes only the order of sums: a short run with and without it agrees to
  // round-off, body by body (matched by creation id), and keeps every contact's history.
  for (bool clumps : {false, true}) {
    DemSystem a = pile(1, clumps), b = pile(1, clumps);
    a.run(1500);
    b.run(1500);
    const auto before = b.contact_stats();
    b.sort_spatially();
    EXPECT_EQ(b.contact_stats().sphere_sphere, before.sphere_sphere);
    a.run(200);
    b.run(200);
    std::vector<int> slot_of(b.body_count());
    for (int k = 0; k < b.body_count(); ++k) slot_of[b.body_id(k)] = k;
    for (int k = 0; k < a.body_count(); ++k) {
      const int kb = slot_of[a.body_id(k)];
      ASSERT_EQ(a.body_position(k), b.body_position(kb)) << "body id " << a.body_id(k);
      ASSERT_LT((a.body_velocity(k) - b.body_velocity(kb)).norm(), 1e-6) << "body id " << a.body_id(k);
    }
  }
}

TEST(DemSystem, PeriodicBoxConservesMomentumAndWrapsBodies) {
  PairProperties p;
  p.restitution = 0.8;
  p.sliding_friction = 0.4;
  p.rolling_friction = 0.02;
  MaterialTable t;
  t.set_default_pair(p);
  t.add({"granite", 1e7, 0.25, 2600});
  Settings s;
  s.gravity = Vec3::Zero();
  s.dt = 1e-5;
  s.threads = 2;
  DemSystem sys(t, s);
  const double L = 0.12;
  for (int a = 0; a < 3; ++a) sys.set_periodic(a, 0.0, L);
  Rng rng(5);
  std::vector<PackItem> items(60, PackItem{nullptr, 0.008, 0});
  PackRequest req;
  req.lo = Vec3::Zero();
  req.hi = Vec3::Constant(L);
  random_pack(sys, items, req, rng);
  for (int b = 0; b < sys.body_count(); ++b)
    sys.set_body_velocity(b, Vec3(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)));
  auto momentum = [&] {
    Vec3 p = Vec3::Zero();
    for (int b = 0; b < sys.body_count(); ++b) p += sys.body_mass(b) * sys.body_velocity(b);
    return p;
  };
  const Vec3 p0 = momentum();
  const Vec3 x0 = sys.body_unwrapped_position(0);
  sys.run(30000);
  EXPECT_LT((momentum() - p0).norm(), 1e-12 * sys.body_count() * sys.body_mass(0));
  for (int b = 0; b < sys.body_count(); ++b)
    for (int a = 0; a < 3; ++a) {
      EXPECT_GE(sys.body_position(b)[a], -0.01);
      EXPECT_LE(sys.body_position(b)[a], L + 0.01);
    }
  EXPECT_GT(sys.energy().dissipated, 0.0);  // they did collide
  EXPECT_GT((sys.body_unwrapped_position(0) - x0).norm(), 0.0);
}

// Free fall under a gravity that changes mid-run, then through renumbering: every body, whatever
// its mass, gains g1 t1 + g2 t2, but for the half kick just after the change. The passes keep
// each body's weight m g apart: it must follow the gravity and the bodies' new order.
TEST(DemSystem, FreeFallFollowsGravityChangesAndRenumbering) {
  Settings s;
  s.dt = 1e-5;
  s.gravity = Vec3(0, 0, -9.81);
  DemSystem sys(granite(), s);
  static const ClumpShape pair = make_clump_shape("pair", {Vec3(-0.004, 0, 0), Vec3(0.004, 0, 0)}, {0.005, 0.003});
  Rng rng(7);
  for (int k = 0; k < 40; ++k) {
    const Vec3 x(0.05 * (k % 8), 0.05 * (k / 8), rng.uniform(0.0, 0.3));
    if (k % 3 == 0)
      sys.add_clump(pair, 0, x);
    else
      sys.add_sphere(x, rng.uniform(0.003, 0.012), 0);
  }
  sys.run(200);
  const Vec3 g2(1.5, -0.5, -3.0);
  sys.set_gravity(g2);
  sys.run(300);
  const int first_body = sys.body_id(0);
  sys.sort_spatially();
  ASSERT_NE(sys.body_id(0), first_body);  // renumbered
  sys.run(300);
  // (The first half kick after the change still takes the last step's force, with g1.)
  const Vec3 expect = 200.5 * s.dt * s.gravity + 599.5 * s.dt * g2;
  for (int b = 0; b < sys.body_count(); ++b)
    ASSERT_LT((sys.body_velocity(b) - expect).norm(), 1e-9 * expect.norm()) << "body " << b;
}

TEST(DemSystem, PeriodicLengthTooShortIsRefused) {
  Settings s;
  DemSystem sys(granite(), s);
  sys.set_periodic(0, 0.0, 0.03);
  sys.add_sphere(Vec3(0.01, 0, 0), 0.01, 0);
  EXPECT_THROW(sys.step(), std::invalid_argument);
}

TEST(DemSystem, ContactHistorySurvivesAddingBodiesMidRun) {
  // A block held by static friction on a slope, with a second body added mid-run far away:
  // the block's contact history is kept, so it moves exactly as when that body was there from
  // the start (and does not slip when its tangential springs would restart from zero).
  PairProperties p;
  p.restitution = 0.3;
  p.sliding_friction = 0.6;
  MaterialTable t;
  t.set_default_pair(p);
  t.add({"granite", 1e8, 0.25, 2700});
  Settings s;
  s.dt = 2e-6;
  const double th = 0.3;
  s.gravity = Vec3(9.81 * std::sin(th), 0, -9.81 * std::cos(th));
  const ClumpShape block = make_clump_shape(
      "block", {Vec3(-0.01, -0.01, 0), Vec3(0.01, -0.01, 0), Vec3(-0.01, 0.01, 0), Vec3(0.01, 0.01, 0)},
      {0.01, 0.01, 0.01, 0.01});
  auto make = [&] {
    DemSystem sys(t, s);
    sys.add_plane(Vec3::Zero(), Vec3(0, 0, 1), 0);
    sys.add_clump(block, 0, Vec3(0, 0, 0.01 - 1e-6));
    return sys;
  };
  DemSystem late = make(), early = make();
  early.add_sphere(Vec3(0, 0.5, 0.5), 0.01, 0, Vec3::Zero());
  early.set_body_velocity(1, Vec3::Zero());
  early.run(10000);
  late.run(10000);
  late.add_sphere(early.body_position(1), 0.01, 0, early.body_velocity(1));
  early.run(10000);
  late.run(10000);
  EXPECT_NEAR(late.body_position(0).x(), early.body_position(0).x(), 1e-12);
  EXPECT_NEAR(late.body_position(0).y(), early.body_position(0).y(), 1e-12);
}

TEST(DemSystem, AStoneOnAFrozenStoneRestsOnItsHertzOverlap) {
  // A sphere dropped onto a frozen sphere that stands on the floor: the frozen one does not
  // move under its weight and the load, the free one comes to rest where the Hertz force of the
  // pair carries its weight: m g = 4/3 E* √R* δ^{3/2}, E* = E / (2 (1 − ν²)), R* = r / 2.
  Settings s;
  s.dt = 1e-6;
  DemSystem sys(granite(), s);
  sys.add_plane(Vec3::Zero(), Vec3(0, 0, 1), 0);
  const double r = 0.01;
  const int low = sys.add_sphere(Vec3(0, 0, r), r, 0);
  const int top = sys.add_sphere(Vec3(0, 0, 3 * r + 1e-4), r, 0);
  sys.set_body_frozen(low, true);
  EXPECT_EQ(sys.frozen_count(), 1);
  sys.run(150000);
  EXPECT_EQ(sys.body_position(low), Vec3(0, 0, r));
  EXPECT_EQ(sys.body_velocity(low), Vec3::Zero());
  const double m = sys.body_mass(top), e_star = 5e8 / (2 * (1 - 0.25 * 0.25));
  const double delta = std::pow(m * 9.81 / (4.0 / 3.0 * e_star * std::sqrt(r / 2)), 2.0 / 3.0);
  EXPECT_LT(sys.body_velocity(top).norm(), 1e-6);
  EXPECT_NEAR(sys.body_position(top).z(), 3 * r - delta, 0.01 * delta) << "δ = " << delta;
  // Both frozen, their contact is no longer evaluated, and a neighbour rebuild (here by
  // renumbering) clears what it last gave out: the force-network output must still show the
  // contact carrying the top sphere's weight.
  sys.set_body_frozen(top, true);
  sys.run(10);
  sys.sort_spatially();
  int pairs = 0;
  for (const auto& c : sys.contacts()) {
    if (c.j < 0) continue;
    ++pairs;
    const double up = sys.sphere_position(c.i).z() > sys.sphere_position(c.j).z() ? 1.0 : -1.0;
    EXPECT_NEAR(up * c.force.z(), m * 9.81, 0.01 * m * 9.81);
    EXPECT_NEAR(std::hypot(c.force.x(), c.force.y()), 0.0, 1e-6 * m * 9.81);
  }
  EXPECT_EQ(pairs, 1);
  // Thawed, the low sphere takes the floor's and the top sphere's load and settles on the floor
  // (found by height: the renumbering may have reordered the bodies).
  sys.set_body_frozen(0, false);
  sys.set_body_frozen(1, false);
  const int lower = sys.body_position(0).z() < sys.body_position(1).z() ? 0 : 1;
  sys.run(50000);
  EXPECT_LT(sys.body_position(lower).z(), r);
}

TEST(DemSystem, FrozenBodiesHoldTheirContactsAndContinueWhenThawed) {
  // Freezing a settling pile for a while and thawing it is the same, bit for bit, as stopping
  // every body where it stands: the contacts' history is held, not lost, and a thawed body
  // starts from the forces it had.
  DemSystem a = pile(1, true);
  a.run(2500);
  const std::string path = ::testing::TempDir() + "/bedtwin-frozen.ckpt";
  a.write_checkpoint(path);
  DemSystem b(granite(), pile_settings(2));
  b.read_checkpoint(path);
  std::vector<Vec3> before(static_cast<std::size_t>(a.body_count()));  // by body id
  const double total_before = a.energy().total();
  EXPECT_GT(a.energy().kinetic_translational, 0.0);
  for (int k = 0; k < a.body_count(); ++k) {
    before[static_cast<std::size_t>(a.body_id(k))] = a.body_position(k);
    a.set_body_frozen(k, true);
    b.set_body_velocity(k, Vec3::Zero());
    b.set_body_angular_velocity(k, Vec3::Zero());
  }
  // The motion taken away is booked (as negative external work): the balance still closes.
  const auto e = a.energy();
  EXPECT_EQ(e.kinetic_translational + e.kinetic_rotational, 0.0);
  EXPECT_NEAR(e.total(), total_before, 1e-9 * std::abs(e.gravitational));
  const auto rebuilds = a.neighbour_rebuilds();
  a.run(400);
  EXPECT_EQ(a.neighbour_rebuilds(), rebuilds);
  for (int k = 0; k < a.body_count(); ++k)
    ASSERT_EQ(a.body_position(k), before[static_cast<std::size_t>(a.body_id(k))]) << "body " << k;
  for (int k = 0; k < a.body_count(); ++k) a.set_body_frozen(k, false);
  EXPECT_EQ(a.frozen_count(), 0);
  a.run(1500);
  b.run(1500);
  std::vector<int> slot_of(static_cast<std::size_t>(b.body_count()));
  for (int k = 0; k < b.body_count(); ++k) slot_of[static_cast<std::size_t>(b.body_id(k))] = k;
  double moved = 0;
  for (int k = 0; k < a.body_count(); ++k) {
    const int kb = slot_of[static_cast<std::size_t>(a.body_id(k))];
    ASSERT_EQ(a.body_position(k), b.body_position(kb)) << "body id " << a.body_id(k);
    moved = std::max(moved, (a.body_position(k) - before[static_cast<std::size_t>(a.body_id(k))]).norm());
  }
  EXPECT_GT(moved, 1e-6);  // the pile was still settling: the comparison tests something
}

TEST(DemSystem, CheckpointsKeepWhichBodiesAreFrozen) {
  DemSystem a = pile(1, true);
  a.run(1500);
  for (int k = 0; k < a.body_count(); k += 2) a.set_body_frozen(k, true);
  const std::string path = ::testing::TempDir() + "/bedtwin-frozen-half.ckpt";
  a.write_checkpoint(path);
  DemSystem c(granite(), pile_settings(2));
  c.read_checkpoint(path);
  EXPECT_EQ(c.frozen_count(), (a.body_count() + 1) / 2);
  std::vector<Vec3> before(static_cast<std::size_t>(a.body_count()));  // by body id
  for (int k = 0; k < a.body_count(); ++k) before[static_cast<std::size_t>(a.body_id(k))] = a.body_position(k);
  a.run(300);
  c.run(300);
  for (int k = 0; k < a.body_count(); ++k) {
    ASSERT_EQ(c.body_frozen(k), a.body_frozen(k)) << "body " << k;
    ASSERT_EQ(c.body_position(k), a.body_position(k)) << "body " << k;
    if (a.body_frozen(k)) {
      ASSERT_EQ(a.body_position(k), before[static_cast<std::size_t>(a.body_id(k))]) << "body " << k;
    }
  }
}

TEST(DemSystem, NewMaterialsMidRunTakeTheirHertzOverlapAndKeepTheClock) {
  // A sphere at rest on the floor carries its weight on the Hertz overlap of the plane pair:
  // m g = 4/3 E* √r δ^{3/2}, E* = E / (2 (1 − ν²)). Ten times the modulus mid-run, the same
  // weight sits on δ × 10^{-2/3}; the step shrinks by √10 and the clock stays.
  Settings s;
  s.dt = 1e-6;
  DemSystem sys(granite(), s);
  sys.add_plane(Vec3::Zero(), Vec3(0, 0, 1), 0);
  const double r = 0.01;
  const int b = sys.add_sphere(Vec3(0, 0, r + 1e-5), r, 0);
  auto overlap = [&](double E) {
    const double e_star = E / (2 * (1 - 0.25 * 0.25));
    return std::pow(sys.body_mass(b) * 9.81 / (4.0 / 3.0 * e_star * std::sqrt(r)), 2.0 / 3.0);
  };
  sys.run(100000);
  const double d0 = overlap(5e8);
  EXPECT_LT(sys.body_velocity(b).norm(), 1e-6);
  EXPECT_NEAR(sys.body_position(b).z(), r - d0, 0.01 * d0);
  const double t0 = sys.time();
  const MaterialTable stiff = granite(5e9);
  // Refused: a step beyond the Rayleigh limit of the new stones, or another material; nothing changes.
  EXPECT_THROW(sys.set_materials(stiff, 1e-4), std::invalid_argument);
  MaterialTable other;
  other.add({"basalt", 5e9, 0.25, 2700});
  EXPECT_THROW(sys.set_materials(other, 1e-7), std::invalid_argument);
  EXPECT_EQ(sys.materials().material(0).youngs_modulus, 5e8);
  EXPECT_EQ(sys.settings().dt, 1e-6);
  sys.set_materials(stiff, 1e-6 / std::sqrt(10.0));
  EXPECT_NEAR(sys.time(), t0, sys.settings().dt);
  sys.run(300000);
  const double d1 = overlap(5e9);
  EXPECT_LT(sys.body_velocity(b).norm(), 1e-6);
  EXPECT_NEAR(sys.body_position(b).z(), r - d1, 0.01 * d1) << "δ = " << d1;
}

namespace {
// A steel sphere resting on a plane that rides on a spring and dashpot (a compliant floor).
struct SupportedFloor {
  static constexpr double kR = 0.05, kE = 2e11, kNu = 0.3, kRho = 7800;
  static constexpr double kMass = 10.0, kStiffness = 5e4;  // the floor's support
  double sphere_mass() const { return 4.0 / 3.0 * M_PI * kR * kR * kR * kRho; }
  static Settings settings(int threads) {
    Settings s;
    s.dt = 2e-7;
    s.threads = threads;
    return s;
  }
  static MaterialTable steel() {
    PairProperties p;
    p.restitution = 0.5;  // damps the fast contact mode; the slow one is the support's
    MaterialTable t;
    t.set_default_pair(p);
    t.add({"steel", kE, kNu, kRho});
    return t;
  }
  // The sphere at its static Hertz overlap under its weight; the support engaged before the
  // first step, holding no load, so the sphere's weight arrives on it as a step.
  static Vec3 resting_centre() {
    const double m = 4.0 / 3.0 * M_PI * kR * kR * kR * kRho;
    const double e_star = kE / (2 * (1 - kNu * kNu));
    return Vec3(0, 0, kR - std::pow(m * 9.81 / (4.0 / 3.0 * e_star * std::sqrt(kR)), 2.0 / 3.0));
  }
  static DemSystem make(double damping, int threads = 1) {
    DemSystem sys(steel(), settings(threads));
    const int floor = sys.add_plane(Vec3::Zero(), Vec3(0, 0, 1), 0);
    sys.add_sphere(resting_centre(), kR, 0);
    sys.support_plane(floor, {kMass, kStiffness, damping});
    return sys;
  }
};
}  // namespace

TEST(DemSystem, ASupportedFloorUnderALoadMovesAsItsOscillator) {
  // The floor and the sphere on it move together as one oscillator of mass m + M on the spring
  // k and dashpot c, under the step M g: u(t) = −(M g / k) [1 − e^{−ζωt} (cos ω_d t +
  // ζ/√(1−ζ²) sin ω_d t)], ω = √(k/(m+M)), ζ = c / (2 √(k (m+M))). The Hertz contact is
  // about 1000 times stiffer than the spring (its own mode, about a seventieth of the period, is
  // damped by the contact's dashpot): the two-body answer differs from the one-body one by ~4e-5
  // of the frequency, well inside the tolerance, 0.2 % of the static sag M g / k (measured: 5.9e-4
  // undamped).
  const SupportedFloor f;
  const double M = f.sphere_mass(), mt = M + SupportedFloor::kMass, k = SupportedFloor::kStiffness;
  const double omega = std::sqrt(k / mt), sag = M * 9.81 / k;
  for (double zeta : {0.0, 0.1}) {
    DemSystem sys = SupportedFloor::make(2 * zeta * std::sqrt(k * mt));
    const double wd = omega * std::sqrt(1 - zeta * zeta);
    const double period = 2 * M_PI / omega;
    const auto steps = static_cast<std::int64_t>(std::llround(2.5 * period / sys.settings().dt));
    double worst = 0.0, worst_load = 0.0;
    for (std::int64_t s = 1; s <= steps; ++s) {
      sys.step();
      if (s % 2000) continue;
      const double t = sys.time(), decay = std::exp(-zeta * omega * t);
      const double u = -sag * (1 - decay * (std::cos(wd * t) + zeta / std::sqrt(1 - zeta * zeta) * std::sin(wd * t)));
      const double v = -sag * omega / std::sqrt(1 - zeta * zeta) * decay * std::sin(wd * t);
      worst = std::max(worst, std::abs(sys.plane_displacement(0) - u));
      // The floor carries the sphere's weight and inertia, M (g + ü).
      const double acc = -omega * omega * (u + sag) - 2 * zeta * omega * v;
      if (t > 0.01)  // after the contact's own mode, rung by the step, has died away
        worst_load = std::max(worst_load, std::abs(sys.plane_load(0) - M * (9.81 + acc)));
      ASSERT_NEAR(sys.planes()[0].point.z(), sys.plane_displacement(0), 1e-15);
    }
    EXPECT_LT(worst, 2e-3 * sag) << "zeta " << zeta << ": worst " << worst / sag << " of the sag";
    EXPECT_LT(worst_load, 2e-3 * M * 9.81) << "zeta " << zeta << ": worst " << worst_load / (M * 9.81) << " of the weight";
  }
}

TEST(DemSystem, ASupportedFloorEngagedUnderALoadHoldsItWhereItIs) {
  // Engaged under the sphere resting on it, the spring holds its weight: the floor stays put
  // (engaged before any step, the weight arrives as a step: the test above).
  DemSystem rest(SupportedFloor::steel(), SupportedFloor::settings(1));
  const int floor = rest.add_plane(Vec3::Zero(), Vec3(0, 0, 1), 0);
  rest.add_sphere(SupportedFloor::resting_centre(), SupportedFloor::kR, 0);
  rest.step();  // the load exists once forces were evaluated
  // A wall added since (as a coupled run adds its sleeper) asks for a new neighbour list; the
  // load of the last evaluation still stands.
  TriangleMesh far;
  far.vertices = {Vec3(1, 1, 1), Vec3(1.1, 1, 1), Vec3(1, 1.1, 1)};
  far.triangles = {{0, 1, 2}};
  rest.add_mesh(far, 0);
  rest.support_plane(floor, {SupportedFloor::kMass, SupportedFloor::kStiffness, 500.0});
  rest.run(20000);
  EXPECT_LT(std::abs(rest.plane_displacement(floor)), 1e-4 * SupportedFloor().sphere_mass() * 9.81 / SupportedFloor::kStiffness);
  // Bad supports are refused naming what is wrong.
  try {
    rest.support_plane(floor, {0.0, 1e5, 0.0});
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("mass"), std::string::npos) << e.what();
  }
  EXPECT_THROW(rest.support_plane(floor, {1.0, -1.0, 0.0}), std::invalid_argument);
  EXPECT_THROW(rest.support_plane(7, {1.0, 1.0, 0.0}), std::out_of_range);
  EXPECT_THROW(rest.set_plane_velocity(floor, Vec3(0, 0, 1)), std::invalid_argument);  // it moves with its support
}

TEST(DemSystem, ASupportedFloorContinuesFromACheckpointBitForBit) {
  const std::string path = ::testing::TempDir() + "/bedtwin-support.ckpt";
  DemSystem full = SupportedFloor::make(100.0, 2);
  full.run(30000);
  DemSystem first = SupportedFloor::make(100.0, 1);
  first.run(12345);
  first.write_checkpoint(path);
  DemSystem resumed(SupportedFloor::steel(), SupportedFloor::settings(2));
  resumed.read_checkpoint(path);
  ASSERT_TRUE(resumed.plane_supported(0));
  resumed.run(30000 - 12345);
  EXPECT_EQ(resumed.plane_displacement(0), full.plane_displacement(0));
  EXPECT_EQ(resumed.planes()[0].point, full.planes()[0].point);
  EXPECT_EQ(resumed.sphere_position(0), full.sphere_position(0));
  EXPECT_NE(full.plane_displacement(0), 0.0);
}

#include <unistd.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "solver/common/atomic_file.h"
#include "solver/dem/resume_journal.h"

TEST(ResumeJournal, RecordsTheBuildsThatComputedARun) {
  // A state saved by one build and resumed by another carries both, oldest first; a state
  // saved before builds were recorded counts as "unrecorded".
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("bedtwin-journal-builds-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  Settings s;
  s.dt = 1e-6;
  DemSystem sys(granite(), s);
  sys.add_sphere(Vec3::Zero(), 0.01, 0);
  const nlohmann::json identity{{"case", 1}};
  const std::string me = bedtwin::dem::build_id();
  EXPECT_NE(me.find('+'), std::string::npos) << me;  // version+commit, or version+unknown
  {
    bedtwin::dem::ResumeJournal j(dir.string(), "test", identity, "inputs");
    EXPECT_TRUE(j.load().is_null());
    EXPECT_EQ(j.builds_of_run(), std::vector<std::string>{me});
    j.save({{"stage", "a"}}, sys);
  }
  auto st = nlohmann::json::parse(bedtwin::read_file((dir / "resume.json").string()));
  EXPECT_EQ(st.at("builds"), nlohmann::json::array({me}));
  st["builds"] = {"0.0.1+feedc0ffee00"};
  bedtwin::write_file_atomic((dir / "resume.json").string(), st.dump());
  {
    bedtwin::dem::ResumeJournal j(dir.string(), "test", identity, "inputs");
    ASSERT_FALSE(j.load().is_null());
    EXPECT_EQ(j.builds_of_run(), (std::vector<std::string>{"0.0.1+feedc0ffee00", me}));
    j.save({{"stage", "b"}}, sys);
    j.save({{"stage", "c"}}, sys);  // once only
  }
  st = nlohmann::json::parse(bedtwin::read_file((dir / "resume.json").string()));
  EXPECT_EQ(st.at("builds"), nlohmann::json::array({"0.0.1+feedc0ffee00", me}));
  st.erase("builds");
  bedtwin::write_file_atomic((dir / "resume.json").string(), st.dump());
  {
    bedtwin::dem::ResumeJournal j(dir.string(), "test", identity, "inputs");
    ASSERT_FALSE(j.load().is_null());
    EXPECT_EQ(j.builds_of_run(), (std::vector<std::string>{"unrecorded", me}));
  }
  fs::remove_all(dir);
}

// The drift tests the rebuild criterion on the spheres it moves, clumps' spheres too: two stones
// 40 mm apart (far beyond the skin) closing at 1 m/s, no gravity, must find each other and
// rebound (a list never rebuilt would let them pass through). Momentum is conserved in the
// collision to rounding.
TEST(DemSystem, ClumpsFarApartMeetOnceTheListsAreRebuilt) {
  for (int threads : {1, 2}) {
    Settings s = pile_settings(threads);
    s.gravity = Vec3::Zero();
    DemSystem sys(granite(), s);
    const ClumpShape stone = make_clump_shape(
        "stone", {Vec3(0, 0, 0), Vec3(0.006, 0.002, 0), Vec3(-0.003, 0.005, 0.004)}, {0.005, 0.004, 0.0035});
    const int a = sys.add_clump(stone, 0, Vec3(0, 0, 0), Quat::Identity(), Vec3(0.5, 0, 0), Vec3::Zero());
    const int b = sys.add_clump(stone, 0, Vec3(0.058, 0.001, 0), Quat::Identity(), Vec3(-0.5, 0, 0), Vec3::Zero());
    const double p0 = sys.body_mass(a) * sys.body_velocity(a).x() + sys.body_mass(b) * sys.body_velocity(b).x();
    sys.run(8000);  // 80 ms: they meet after about 40 ms
    EXPECT_GT(sys.neighbour_rebuilds(), 1) << threads << " thread(s)";
    EXPECT_LT(sys.body_velocity(a).x(), 0.0) << "the first stone did not rebound (" << threads << " thread(s))";
    EXPECT_GT(sys.body_velocity(b).x(), 0.0) << "the second stone did not rebound (" << threads << " thread(s))";
    const double p1 = sys.body_mass(a) * sys.body_velocity(a).x() + sys.body_mass(b) * sys.body_velocity(b).x();
    EXPECT_NEAR(p1, p0, 1e-9 * std::abs(sys.body_mass(a) * 0.5));
  }
}
