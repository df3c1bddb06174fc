// The bed builder (solver/bed/builder, deposit): void ratio against a lattice, the heightmap,
// and a small bed built end to end (profile, sleeper, equilibrium, gradation, save and load).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <optional>
#include <set>
#include <nlohmann/json.hpp>

#include "solver/bed/builder.h"
#include "solver/bed/deposit.h"
#include "solver/probes/probes.h"

namespace bb = bedtwin::bed;
namespace bd = bedtwin::dem;
using bd::Vec3;

namespace {
constexpr double kPi = 3.14159265358979323846;

bd::DemSystem plain_system() {
  bd::MaterialTable mt;
  mt.add({"granite", 5e8, 0.25, 2650});
  bd::Settings s;
  s.dt = 1e-6;
  return bd::DemSystem(mt, s);
}

nlohmann::json mini_config() {
  std::ifstream f(std::string(BEDTWIN_SOURCE_DIR) + "/tests/data/bed/mini-bed.json");
  return nlohmann::json::parse(f);
}

// A smaller bed than the mini one: 14–20 mm stones, a shorter sleeper and bay, one preload cycle.
nlohmann::json small_config() {
  auto j = mini_config();
  j["curve"] = {{"name", "14-20 mm"}, {"sieves_mm", {14, 20}}, {"passing_percent", {0, 100}}};
  j["section"]["sleeper_length_m"] = 0.1;
  j["section"]["top_width_m"] = 0.1;
  j["section"]["spacing_m"] = 0.1;
  j["section"]["sleeper_width_m"] = 0.05;
  j["compaction"]["cycles"] = 1;
  return j;
}
}  // namespace

TEST(VoidRatio, SimpleCubicLatticeGivesSixOverPiMinusOne) {
  // Spheres of radius R on a cubic lattice of spacing 2R fill π/6 of space: e = 6/π − 1 =
  // 0.9099. A box of whole lattice cells, sampled at R/12: within 1 %.
  auto sys = plain_system();
  const double R = 0.01;
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j)
      for (int k = 0; k < 6; ++k) sys.add_sphere(Vec3(2 * R * i + R, 2 * R * j + R, 2 * R * k + R), R, 0);
  bb::AxisBox box{Vec3(2 * R, 2 * R, 2 * R), Vec3(10 * R, 10 * R, 10 * R)};
  const auto v = bb::void_ratio_in_box(sys, box, R / 12);
  EXPECT_NEAR(v.void_ratio_spheres, 6.0 / kPi - 1.0, 0.01 * (6.0 / kPi - 1.0));
  // Each sphere standing for a stone 10 % larger than itself scales the solid by 1.1.
  const auto f = bb::void_ratio_in_box(sys, box, R / 12, std::vector<double>(216, 1.1));
  EXPECT_NEAR(f.solid_stones, 1.1 * v.solid_spheres, 1e-12);
  EXPECT_TRUE(f.stones_resolved());
  EXPECT_TRUE(f.to_json().at("void_ratio_stones_resolved").get<bool>());
  // Scaled by 2 the cubic packing's 52 % solid would be 105 % of the box: the estimate is capped
  // at the box and said to be unresolved, not reported as a void ratio of zero that it is not.
  const auto g = bb::void_ratio_in_box(sys, box, R / 12, std::vector<double>(216, 2.0));
  EXPECT_DOUBLE_EQ(g.solid_stones, box.volume());
  EXPECT_FALSE(g.stones_resolved());
  EXPECT_FALSE(g.to_json().at("void_ratio_stones_resolved").get<bool>());
}

TEST(VoidRatio, CountsPeriodicImagesAcrossTheBoundary) {
  // A sphere just inside x = 0 of a periodic x ∈ [0, 0.2) reaches into a box at the far end
  // through its image: half of it lies beyond the boundary.
  auto sys = plain_system();
  sys.set_periodic(0, 0.0, 0.2);
  const double R = 0.01;
  sys.add_sphere(Vec3(0.0 + 1e-9, 0.05, 0.05), R, 0);
  bb::AxisBox far{Vec3(0.18, 0.03, 0.03), Vec3(0.2, 0.07, 0.07)};
  const auto v = bb::void_ratio_in_box(sys, far, R / 20);
  EXPECT_NEAR(v.solid_spheres, 0.5 * 4.0 / 3.0 * kPi * R * R * R, 0.03 * 0.5 * 4.0 / 3.0 * kPi * R * R * R);
}

TEST(Heightmap, HoldsTheHighestTopOverEveryTouchedCell) {
  bb::Heightmap hm(Eigen::Vector2d(0, 0), Eigen::Vector2d(0.1, 0.1), 0.01, false, 0.0);
  hm.add_sphere(Vec3(0.05, 0.05, 0.02), 0.01);  // top at 0.03, disc touches cells 4..5 (and their corners)
  EXPECT_DOUBLE_EQ(hm.at(4, 4), 0.03);
  EXPECT_DOUBLE_EQ(hm.at(5, 5), 0.03);
  EXPECT_DOUBLE_EQ(hm.at(8, 8), 0.0);
  // A stone of radius 5 mm next to it sees the sphere's top in the cells it shares.
  EXPECT_DOUBLE_EQ(hm.highest_under(0.064, 0.05, 0.005), 0.03);
  EXPECT_DOUBLE_EQ(hm.highest_under(0.085, 0.05, 0.005), 0.0);
  // Periodic along x: a disc over x = 0 marks the last column too.
  bb::Heightmap per(Eigen::Vector2d(0, 0), Eigen::Vector2d(0.1, 0.1), 0.01, true, 0.0);
  per.add_sphere(Vec3(0.001, 0.05, 0.02), 0.004);
  EXPECT_DOUBLE_EQ(per.at(9, 5), 0.024);
  EXPECT_DOUBLE_EQ(per.at(0, 5), 0.024);
}

TEST(BedBuilder, OptionErrorsNameTheField) {
  auto expect_error = [](nlohmann::json j, const std::string& field) {
    try {
      bb::bed_build_options_from_json(j, "bed.json");
      FAIL() << "accepted: " << j.dump();
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  auto j = mini_config();
  j["spheres_per_sone"] = 8;
  expect_error(j, "bed.json.spheres_per_sone: unknown key");
  j = mini_config();
  j["preset"] = "full9";
  expect_error(j, "full9");
  j = mini_config();
  j["section"]["side_slope"] = 0.1;
  expect_error(j, "bed.json.section.side_slope");
  j = mini_config();
  j["compaction"]["cycles"] = "fifty";
  expect_error(j, "bed.json.compaction.cycles: expected a finite number");
  j = mini_config();
  j["spheres_per_stone"] = 2.5;
  expect_error(j, "bed.json.spheres_per_stone");
  // And the file as shipped reads back to what it says.
  const auto o = bb::bed_build_options_from_json(mini_config(), "mini");
  EXPECT_EQ(o.spheres_per_stone, 4);
  EXPECT_DOUBLE_EQ(o.compaction.max_force, 40.0);
  EXPECT_DOUBLE_EQ(o.section.depth_below_sleeper, 0.07);
  const auto back = bb::bed_build_options_from_json(bb::to_json(o), "round trip");
  EXPECT_EQ(bb::to_json(back), bb::to_json(o));
}

TEST(BedBuilder, SmallBedFillsItsProfileCarriesItsSleeperAndReloads) {
  // tests/data/bed/mini-bed.json: a slice (periodic, half width) scaled to 10–20 mm stones.
  auto o = bb::bed_build_options_from_json(mini_config(), "mini");
  o.threads = 1;  // the suite runs tests side by side; the bed does not depend on it
  auto bed = bb::build_bed(o);
  const auto& sys = *bed.sys;
  const auto& xs = o.section;
  const auto& r = bed.report;
  ASSERT_GT(r.stones, 300);
  // Inside the profile: no sphere above the surface by more than the largest stone, none
  // through the base, none inside the sleeper beyond the overlap guard. The largest stone is
  // measured on the stones themselves (the extent of each one's spheres): a stone passing the
  // 20 mm sieve can be longer than 20 mm, and one lying on the base beyond the toe, or on the
  // slope, stands that high above the profile.
  double dmax = 0.0;
  for (int s = 0; s < sys.sphere_count(); ++s)
    for (int t = s; t < sys.sphere_count() && sys.sphere_body(t) == sys.sphere_body(s); ++t)
      dmax = std::max(dmax, (sys.sphere_position(s) - sys.sphere_position(t)).norm() +
                                sys.sphere_radius(s) + sys.sphere_radius(t));
  EXPECT_GT(dmax, 0.0199);  // the grading's largest sieve, 20 mm
  EXPECT_LT(dmax, 0.040);   // and no stone twice that
  ASSERT_EQ(bed.sleepers.size(), 1u);
  const auto& sl = bed.sleepers[0];
  double zb = 1e300;
  for (const auto& v : sys.mesh(sl.mesh).vertices) zb = std::min(zb, v.z());
  for (int s = 0; s < sys.sphere_count(); ++s) {
    const Vec3 x = sys.sphere_position(s);
    const double rad = sys.sphere_radius(s);
    EXPECT_LE(x.z() + rad, xs.surface(x.y()) + dmax) << "sphere " << s;
    EXPECT_GE(x.z(), 0.75 * rad) << "sphere " << s;
    const bool over = std::abs(x.x() - sl.x_centre) < 0.5 * xs.sleeper_width && x.y() < 0.5 * xs.sleeper_length;
    if (over && x.z() + 0.75 * rad > zb && x.z() - 0.75 * rad < zb + xs.sleeper_height)
      ADD_FAILURE() << "sphere " << s << " at z " << x.z() << " is inside the sleeper (" << zb << " to " << zb + xs.sleeper_height << ")";
  }
  EXPECT_GT(r.sleeper_contacts, 5);
  // The preload pushed it down, and it stayed down (settlement does not recover).
  EXPECT_GT(r.sleeper_settlement, 0.0);
  ASSERT_EQ(r.cycle_settlement.size(), 3u);
  EXPECT_GE(r.cycle_settlement[2], r.cycle_settlement[0] - 1e-5);
  // Gradation of the stones in the bed, against the target at every sieve.
  EXPECT_LT(r.max_gradation_deviation, 0.05);
  // The void ratio of the model's spheres is that of a loose random packing of few-sphere
  // clumps: between 0.4 and 1.6.
  EXPECT_GT(r.after_compaction.void_ratio_spheres, 0.4);
  EXPECT_LT(r.after_compaction.void_ratio_spheres, 1.6);
  EXPECT_LE(r.after_compaction.void_ratio_spheres, r.before_compaction.void_ratio_spheres + 0.01);

  // The sleeper rests on the ballast: over 0.05 s with the sleeper free, the bed carries its
  // weight (static equilibrium, 2 %).
  {
    const double weight = bed.sleepers[0].mass * 9.81;
    double sum = 0;
    const int n = static_cast<int>(0.05 / sys.settings().dt);
    for (int k = 0; k < n; ++k) {
      bb::run_bed(bed, 1);
      sum += sys.mesh_force(sl.mesh).z();
    }
    EXPECT_NEAR(sum / n, weight, 0.02 * weight);
  }
  // A loading program on the bed, F4 = ½A0[sin(2πft − π/2) + 1] on the slice's one sleeper
  // (number 4): over whole cycles the bed carries the sleeper's weight plus the mean load A0/2
  // (half of it on the half-width model), within 5 %.
  {
    const double a0 = 80.0;
    const auto prog = bedtwin::loading::parse_loading(nlohmann::json::parse(
        R"({"stages": [{"type": "cyclic", "amplitude_kN": 0.08, "frequency_Hz": 10, "cycles": 2, "actuators": ["F4"]}]})"));
    const auto run = bedtwin::probes::run_program_on_bed(bed, prog, "");
    const auto& s4 = run.summary["sleepers"][0];
    EXPECT_EQ(s4["sleeper"], 4);
    const double expected = bed.sleepers[0].mass * 9.81 + 0.5 * 0.5 * a0;
    EXPECT_NEAR(s4["mean_reaction_kN"].get<double>() * 1e3, expected, 0.05 * expected);
    EXPECT_GE(s4["contacts_max"].get<double>(), s4["contacts_mean"].get<double>());
    EXPECT_GT(s4["contacts_mean"].get<double>(), 5);
    ASSERT_EQ(run.summary["points"].size(), 3u);  // points 2, 3, 4: the ones under sleeper 4
    EXPECT_NEAR(static_cast<double>(run.rows.size()), 200.0, 2.0);  // 0.2 s at ~1 kHz (a whole number of steps per sample)
    // The study's finding: the ballast right under the sleeper moves most, at the base least.
    EXPECT_GT(run.summary["points"][0]["max_displacement_mm"].get<double>(), run.summary["points"][2]["max_displacement_mm"].get<double>());
    // F3 acts on sleeper 3, which a slice does not have: refused, naming the field.
    const auto f3 = bedtwin::loading::parse_loading(nlohmann::json::parse(
        R"({"stages": [{"type": "cyclic", "amplitude_kN": 0.08, "frequency_Hz": 10, "cycles": 1}]})"));
    try {
      bedtwin::probes::run_program_on_bed(bed, f3, "");
      FAIL() << "F3 on a slice was accepted";
    } catch (const bedtwin::loading::LoadingError& e) {
      EXPECT_EQ(e.field(), "loading.stages[0].actuators");
    }
  }
  // Saved and reloaded, the bed continues bitwise as the one in memory.
  const auto dir = std::filesystem::temp_directory_path() / "bedtwin-test-minibed";
  std::filesystem::remove_all(dir);
  bb::save_bed(bed, dir.string());
  auto loaded = bb::load_bed(dir.string(), 1);
  ASSERT_EQ(loaded.sys->body_count(), sys.body_count());
  EXPECT_EQ(loaded.stone_template, bed.stone_template);
  bb::run_bed(bed, 300);
  bb::run_bed(loaded, 300);
  EXPECT_EQ(loaded.sleepers[0].velocity, bed.sleepers[0].velocity);
  for (int b = 0; b < sys.body_count(); ++b) ASSERT_EQ(loaded.sys->body_position(b), bed.sys->body_position(b)) << "body " << b;
  // A loading program on the saved bed, stopped after 50 samples and resumed on the bed loaded
  // afresh: the same series, bit for bit, as the run that never stopped.
  {
    const auto prog = bedtwin::loading::parse_loading(nlohmann::json::parse(
        R"({"stages": [{"type": "cyclic", "amplitude_kN": 0.08, "frequency_Hz": 10, "cycles": 1, "actuators": ["F4"]}]})"));
    auto fresh = bb::load_bed(dir.string(), 1);
    const auto whole = bedtwin::probes::run_program_on_bed(fresh, prog, dir.string());
    bedtwin::probes::BedRunOptions ro;
    ro.resume_dir = (dir / "run-resume").string();
    ro.identity = {{"test", "resume"}};
    int polls = 0;
    ro.should_stop = [&polls] { return ++polls >= 50; };
    auto first = bb::load_bed(dir.string(), 1);
    const auto part = bedtwin::probes::run_program_on_bed(first, prog, dir.string(), ro);
    EXPECT_TRUE(part.summary["stopped"].get<bool>());
    EXPECT_TRUE(part.summary["saved"].get<bool>());
    ASSERT_EQ(part.rows.size(), 50u);
    ro.should_stop = nullptr;
    auto second = bb::load_bed(dir.string(), 1);
    const auto rest = bedtwin::probes::run_program_on_bed(second, prog, dir.string(), ro);
    EXPECT_FALSE(rest.summary["stopped"].get<bool>());
    ASSERT_EQ(rest.rows.size(), whole.rows.size());
    for (std::size_t r = 0; r < whole.rows.size(); ++r) ASSERT_EQ(rest.rows[r], whole.rows[r]) << "row " << r;
    EXPECT_EQ(rest.summary["sleepers"], whole.summary["sleepers"]);
    EXPECT_EQ(rest.summary["points"], whole.summary["points"]);
    EXPECT_FALSE(std::filesystem::exists(dir / "run-resume" / "resume.json"));
  }
  // A damaged checkpoint is refused with its name.
  {
    std::ofstream(dir / "bed.ckpt", std::ios::binary | std::ios::trunc) << "BTDEMCK1 truncated";
  }
  try {
    bb::load_bed(dir.string());
    FAIL() << "a damaged checkpoint was accepted";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("bed.ckpt"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

TEST(BedBuilder, SameBedForOneAndTwoThreadsAndAfterStops) {
  // A smaller bed than the one above, built on one and on two threads: every stone at the same
  // place, bit for bit.
  auto o = bb::bed_build_options_from_json(small_config(), "small");
  o.threads = 1;
  const auto one = bb::build_bed(o);
  o.threads = 2;
  const auto two = bb::build_bed(o);
  ASSERT_EQ(one.sys->body_count(), two.sys->body_count());
  ASSERT_GT(one.sys->body_count(), 50);
  for (int b = 0; b < one.sys->body_count(); ++b) {
    ASSERT_EQ(one.sys->body_id(b), two.sys->body_id(b));
    ASSERT_EQ(one.sys->body_position(b), two.sys->body_position(b)) << "body " << b;
  }
  EXPECT_EQ(one.report.to_json()["after_compaction"], two.report.to_json()["after_compaction"]);
  EXPECT_EQ(one.report.cycle_settlement, two.report.cycle_settlement);

  // Stopped again and again and resumed each time from its last resume point: first after 75
  // polls of should_stop (15 000 steps, in the first rain), then 350 (from there past the
  // levelling into the cribs' rain), then every 60 (into the settling and the preload): the same
  // bed, bit for bit, as the build that never stopped.
  const auto dir = std::filesystem::temp_directory_path() / "bedtwin-test-resume";
  std::filesystem::remove_all(dir);
  o.threads = 1;
  o.resume_dir = dir.string();
  std::set<std::string> stages;
  std::string details;
  std::optional<bb::Bed> three;
  int stops = 0;
  for (; stops < 60 && !three; ++stops) {
    int polls = 0;
    const int limit = stops == 0 ? 75 : stops == 1 ? 350 : 60;
    o.should_stop = [&polls, limit] { return ++polls >= limit; };
    try {
      three = bb::build_bed(o);
    } catch (const bb::BuildStopped&) {
      const auto rp = bb::read_resume_point(dir.string());
      ASSERT_FALSE(rp.stage.empty()) << "stop " << stops << " left no resume point";
      stages.insert(rp.stage);
      details += rp.detail + "; ";
    }
  }
  ASSERT_TRUE(three) << "the build did not finish in " << stops << " resumed attempts";
  EXPECT_GE(stops, 4);
  // Raining under the sleepers (0), the cribs (1) and the preload (4) were among the stops.
  for (const char* st : {"0", "1", "4"}) EXPECT_TRUE(stages.count(st)) << "no stop in stage " << st << " (" << details << ")";
  // The points stay for the caller, who removes them once the bed is saved.
  EXPECT_TRUE(std::filesystem::exists(dir / "resume.json"));
  ASSERT_EQ(three->sys->body_count(), one.sys->body_count());
  for (int b = 0; b < one.sys->body_count(); ++b) {
    ASSERT_EQ(three->sys->body_id(b), one.sys->body_id(b));
    ASSERT_EQ(three->sys->body_position(b), one.sys->body_position(b)) << "body " << b << " after " << stops << " stops";
  }
  EXPECT_EQ(three->report.cycle_settlement, one.report.cycle_settlement);
  EXPECT_EQ(three->report.to_json()["after_compaction"], one.report.to_json()["after_compaction"]);
  EXPECT_EQ(three->report.sphere_steps, one.report.sphere_steps);
  // Another bed's options do not resume from this folder's points.
  bedtwin::dem::clear_resume_points(dir.string());
  EXPECT_FALSE(std::filesystem::exists(dir / "resume.json"));
  int polls = 0;
  o.should_stop = [&polls] { return ++polls >= 60; };
  EXPECT_THROW(bb::build_bed(o), bb::BuildStopped);
  o.seed += 1;
  o.should_stop = nullptr;
  try {
    bb::build_bed(o);
    FAIL() << "a resume state of other options was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("other bed options"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

TEST(BedBuilder, ShippedBedProgramsRead) {
  // The example bed programs carry options the builder accepts (the slice with the calibrated
  // ballast, the small one as the suite builds it).
  for (const char* name : {"bed-slice.json", "bed-small.json"}) {
    std::ifstream f(std::string(BEDTWIN_SOURCE_DIR) + "/examples/programs/" + name);
    const auto p = nlohmann::json::parse(f);
    ASSERT_EQ(p["type"], "bed") << name;
    const auto o = bb::bed_build_options_from_json(p["bed"], name);
    EXPECT_NO_THROW(o.section.validate()) << name;
  }
  std::ifstream f(std::string(BEDTWIN_SOURCE_DIR) + "/examples/programs/bed-slice.json");
  const auto o = bb::bed_build_options_from_json(nlohmann::json::parse(f)["bed"], "slice");
  EXPECT_EQ(o.preset, "slice");
  EXPECT_NEAR(o.ballast.rolling_friction, 0.470, 0.01);  // the calibrated ballast, not the study's 0.03
  EXPECT_EQ(o.compaction.cycles, 50);
}

TEST(BedBuilder, SoftDepositionEndsAtTheStonesModulusPacksAlikeAndResumes) {
  // The small bed deposited with stones ten times softer than its own (the step √10 longer),
  // ramped to their modulus before the preload, against the same bed deposited stiff.
  auto o = bb::bed_build_options_from_json(small_config(), "small");
  o.threads = 1;
  const auto stiff = bb::build_bed(o);
  const double E = o.ballast.youngs_modulus;
  o.deposit_modulus = 0.1 * E;
  const auto soft = bb::build_bed(o);
  // The saved bed is one of the stones' own modulus and step (the Rayleigh step ∝ 1/√E).
  EXPECT_EQ(soft.options.ballast.youngs_modulus, E);
  EXPECT_NEAR(soft.report.time_step / stiff.report.time_step, 1.0, 1e-12);
  EXPECT_EQ(soft.sys->settings().dt, soft.report.time_step);
  ASSERT_EQ(soft.report.stiffening.size(), 1u);
  EXPECT_EQ(soft.report.stiffening[0]["from_Pa"].get<double>(), 0.1 * E);
  EXPECT_EQ(soft.report.stiffening[0]["to_Pa"].get<double>(), E);
  // The ramp lifts the sleeper; the preload's settlement counts from where it left it, and the
  // preload pushes it down: at the end of its cycle, still under the cycle's least load, the
  // sleeper stands lower than where the preload began. What stays after the bed comes to rest
  // unloaded follows the packing on a bed this small: 2026-12-25, 0.217 mm at the cycle's end
  // and −0.006 mm at rest (the stiff deposition 0.734 and 0.514 mm).
  EXPECT_GT(soft.report.stiffening[0]["sleeper_rise_mm"].get<double>(), 0.0);
  ASSERT_EQ(soft.report.cycle_settlement.size(), 1u);
  EXPECT_GT(soft.report.cycle_settlement[0], 0.0);
  // The phases in order; their simulated times add up to the report's.
  std::vector<std::string> names;
  double sim = 0, wall = 0;
  for (const auto& p : soft.report.phases) {
    names.push_back(p["phase"]);
    sim += p["simulated_s"].get<double>();
    wall += p["wall_s"].get<double>();
  }
  const std::vector<std::string> expected{"under-sleeper layer, levelled", "cribs and shoulders, trimmed", "settled",
                                          "stiffened to 0.100 GPa", "compaction, 1 cycles"};
  EXPECT_EQ(names, expected);
  EXPECT_NEAR(sim, soft.report.simulated_s, 1e-9 * sim);
  EXPECT_LE(wall, soft.report.wall_s + 1e-9);
  // Cheaper: the deposition (every phase before the ramp) took fewer sphere-steps by nearly
  // the ratio of the steps, √10 (the heap's settling is judged in seconds, not steps).
  EXPECT_LT(soft.report.sphere_steps, 0.65 * stiff.report.sphere_steps);  // measured 0.50–0.55 over three seeds
  // Packs within the spread of the stiff deposition: three seeds gave sphere-model void ratios
  // of 0.64, 0.74 and 0.77 after the preload stiff, 0.82, 0.77 and 0.79 deposited soft (this
  // bed's control volume holds a few stones; the slice's figures are in docs/bed.md).
  EXPECT_NEAR(soft.report.after_compaction.void_ratio_spheres, stiff.report.after_compaction.void_ratio_spheres, 0.2);

  // Stopped in the ramp (it resumes from the settled soft bed and ramps again) and in the
  // preload after it (it resumes at the stones' modulus and step): the same bed, bit for bit.
  const auto dir = std::filesystem::temp_directory_path() / "bedtwin-test-soft-resume";
  std::filesystem::remove_all(dir);
  o.resume_dir = dir.string();
  std::optional<bb::Bed> resumed;
  std::vector<std::string> points;
  for (int attempt = 0; attempt < 3 && !resumed; ++attempt) {
    bool ramping = false, stiffened = false;
    int polls_after = 0;
    o.on_progress = [&](const std::string& phase, double, const std::string& detail) {
      if (phase == "stiffen" && detail.rfind("stage 10 ", 0) == 0) ramping = true;
      if (phase == "stiffened") stiffened = true;
    };
    o.should_stop = [&, attempt] {
      if (attempt == 0) return ramping;
      if (attempt == 1 && stiffened) return ++polls_after >= 30;
      return false;
    };
    try {
      resumed = bb::build_bed(o);
    } catch (const bb::BuildStopped&) {
      points.push_back(bb::read_resume_point(dir.string()).detail);
    }
  }
  ASSERT_TRUE(resumed);
  const std::vector<std::string> expected_points{"settled, void ratio measured", "compaction, 0 cycles"};
  EXPECT_EQ(points, expected_points);
  ASSERT_EQ(resumed->sys->body_count(), soft.sys->body_count());
  for (int b = 0; b < soft.sys->body_count(); ++b) ASSERT_EQ(resumed->sys->body_position(b), soft.sys->body_position(b)) << "body " << b;
  EXPECT_EQ(resumed->report.cycle_settlement, soft.report.cycle_settlement);
  EXPECT_EQ(resumed->report.stiffening[0]["void_ratio_spheres"], soft.report.stiffening[0]["void_ratio_spheres"]);
  EXPECT_EQ(resumed->sys->settings().dt, soft.sys->settings().dt);
  // The resumed build's phases: the same names, simulated times adding up, wall times no more
  // than the build's (summed over the three attempts).
  double rsim = 0, rwall = 0;
  for (const auto& p : resumed->report.phases) rsim += p["simulated_s"].get<double>(), rwall += p["wall_s"].get<double>();
  EXPECT_EQ(resumed->report.phases.size(), expected.size());
  EXPECT_NEAR(rsim, resumed->report.simulated_s, 1e-9 * rsim);
  EXPECT_LE(rwall, resumed->report.wall_s + 1e-9);
  std::filesystem::remove_all(dir);
  // A deposit modulus at or above the stones' is refused, naming the field.
  o.resume_dir.clear();
  o.deposit_modulus = E;
  try {
    bb::build_bed(o);
    FAIL() << "a deposit modulus equal to the stones' was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("bed.deposit_youngs_modulus_Pa"), std::string::npos) << e.what();
  }
}
