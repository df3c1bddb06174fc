// The confirming re-run in the coupled model (analysis/confirm.h): which causes the coupled scene
// carries and how, the scene's actuator gain, and the refusals that protect a confirmation from
// a run of another scene.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "analysis/benchlog.h"
#include "analysis/confirm.h"
#include "analysis/synth.h"
#include "solver/common/atomic_file.h"
#include "solver/coupling/scene.h"
#include "solver/probes/probes.h"

namespace bedtwin::analysis {
namespace {

namespace fs = std::filesystem;

json tiny_scene() { return json::parse(read_file(std::string(BEDTWIN_SOURCE_DIR) + "/tests/data/coupled/tiny.json")); }

// Runs `scene` into a fresh temporary folder and returns its series: the header line, then the rows.
std::pair<std::string, std::vector<std::vector<double>>> run_series(const json& scene, const std::string& tag) {
  const fs::path dir = fs::temp_directory_path() / ("bedtwin-confirm-" + tag + "-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  coupling::CoupledRunOptions o;
  o.out_dir = dir.string();
  coupling::run_coupled_scene(scene, BEDTWIN_SOURCE_DIR, o);
  std::ifstream in(dir / "series.csv");
  std::string header, line;
  std::getline(in, header);
  std::vector<std::vector<double>> rows;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string c;
    rows.emplace_back();
    while (std::getline(ss, c, ',')) rows.back().push_back(std::stod(c));
  }
  fs::remove_all(dir);
  return {header, rows};
}

// Each of `bad` as load.KEY of the tiny scene is refused, naming load.KEY.
void expect_load_key_refused(const std::string& key, const std::vector<json>& bad) {
  for (const json& b : bad) {
    json s = tiny_scene();
    s["load"][key] = b;
    coupling::CoupledRunOptions dry;
    dry.dry_run = true;
    try {
      coupling::run_coupled_scene(s, BEDTWIN_SOURCE_DIR, dry);
      ADD_FAILURE() << key << " " << b.dump() << " accepted";
    } catch (const coupling::CoupledSceneError& e) {
      EXPECT_NE(std::string(e.what()).find("load." + key), std::string::npos) << e.what();
    }
  }
}

// The scene's load.gain multiplies the actuator force the sleeper receives: every sample of the
// actuator load equals gain · ½A0[sin(2πft + φ) + 1] · min(1, t/ramp) (Eq. 11) to rounding.
TEST(Confirm, SceneLoadGainScalesTheDeliveredForce) {
  json scene = tiny_scene();
  scene["load"]["gain"] = 1.25;
  scene["coupling"]["steps"] = 600;
  scene["output"] = {{"every", 50}, {"vtu", false}};
  const auto [header, series] = run_series(scene, "gain");
  ASSERT_EQ(header.rfind("time_s,sleeper_settlement_m,sleeper_acceleration_m/s^2,actuator_load_N", 0), 0u) << header;
  const json& l = scene["load"];
  const double A0 = l["A0"], f = l["frequency"], phase = l["phase"], ramp = l["ramp"];
  int rows = 0;
  double max_load = 0;
  for (const auto& v : series) {
    const double t = v[0];
    const double expected = 1.25 * std::min(1.0, t / ramp) * 0.5 * A0 * (std::sin(2 * M_PI * f * t + phase) + 1.0);
    EXPECT_NEAR(v[3], expected, 1e-9 * A0) << "t = " << t;
    max_load = std::max(max_load, v[3]);
    ++rows;
  }
  EXPECT_GE(rows, 12);
  EXPECT_GT(max_load, 0.0);
  // Out of range or not a number: refused, naming the key.
  expect_load_key_refused("gain", {json(0.0), json(-1.0), json("1.2")});
}

// The scene's load.lag delivers the command through the actuator's first-order lag: every sample
// of the actuator load equals the closed form of τy' + y = ½A0[sin(2πft + φ) + 1] from
// y(0) = u(0), times the gain (1e-6 of A0: the lag's grid is the MFBD step), the hydraulics
// column carries the lagged command without the gain, and the lag shows against the command. Bad values are refused
// naming the key.
TEST(Confirm, SceneLoadLagDelaysTheDeliveredForce) {
  json scene = tiny_scene();
  const double tau = 0.004;
  scene["load"]["lag"] = tau;
  scene["load"]["gain"] = 0.9;
  scene["load"]["ramp"] = 0.0;
  scene["load"]["frequency"] = 50.0;  // a third of a cycle in the tiny run's 600 MFBD steps (6 ms)
  scene["load"]["A0"] = 2000.0;       // without a ramp: the load the tiny bed takes at once
  scene["bed"]["dt"] = 5e-6, scene["bed"]["steps"] = 6000;  // the same settling time
  scene["coupling"]["substeps"] = 2;                        // the lag's grid is the MFBD step, two DEM steps
  scene["coupling"]["steps"] = 600;
  scene["output"] = {{"every", 10}, {"vtu", false}};
  const auto [header, series] = run_series(scene, "lag");
  ASSERT_EQ(header.rfind("time_s,sleeper_settlement_m,sleeper_acceleration_m/s^2,actuator_load_N", 0), 0u) << header;
  ASSERT_NE(header.find(",actuator_hydraulic_N"), std::string::npos) << header;
  const json& l = scene["load"];
  const double A0 = l["A0"], w = 2 * M_PI * l["frequency"].get<double>(), phase = l["phase"], wt = w * tau;
  auto lagged = [&](double t) {
    const double d = 1 + wt * wt, s0 = (std::sin(phase) - wt * std::cos(phase)) / d;
    return 0.5 * A0 * (1 + (std::sin(w * t + phase) - wt * std::cos(w * t + phase)) / d + (std::sin(phase) - s0) * std::exp(-t / tau));
  };
  int rows = 0;
  double lag_seen = 0;
  for (const auto& v : series) {
    const double t = v[0];
    EXPECT_NEAR(v[3], 0.9 * lagged(t), 1e-6 * A0) << "t = " << t;
    EXPECT_NEAR(v.back(), lagged(t), 1e-6 * A0) << "t = " << t;  // the hydraulics: without the gain
    lag_seen = std::max(lag_seen, std::abs(v.back() - 0.5 * A0 * (std::sin(w * t + phase) + 1)));
    ++rows;
  }
  EXPECT_GE(rows, 50);
  EXPECT_GT(lag_seen, 0.1 * A0);  // the lag is far from the command at 50 Hz and 4 ms
  expect_load_key_refused("lag", {json(-0.01), json(2.0), json("0.03")});
}

// A bench log's oil pressure from a coupled run follows the run's hydraulics where its actuator
// lags (the actuator_hydraulic_N column) and the program's command where it does not; the force
// channel is the whole actuator's delivered load either way, also from a half-width run.
TEST(Confirm, TheLogsOilPressureFollowsTheLaggedHydraulics) {
  const json program = json::parse(read_file(std::string(BEDTWIN_SOURCE_DIR) + "/examples/programs/bench-coupled-40kN.json"));
  const loading::LoadingProgram prog = loading::parse_loading(program["loading"], "loading");
  const double pa_per_N = prog.pressure_for_force(prog.main_stage()->amplitude_N) * 1e6 / prog.main_stage()->amplitude_N;
  const fs::path dir = fs::temp_directory_path() / ("bedtwin-confirm-p4-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  for (const bool lagged : {false, true}) {
    // A half-width run (its summary's load_share 0.5) carries half the actuator: F4 is the whole.
    const double share = lagged ? 0.5 : 1.0;
    if (lagged) write_file_atomic((dir / "summary.json").string(), json{{"load_share", 0.5}}.dump());
    {
      std::ofstream out(dir / "series.csv");
      out << "time_s,sleeper_settlement_m,sleeper_acceleration_m/s^2,actuator_load_N,bed_reaction_N" << (lagged ? ",actuator_hydraulic_N" : "") << "\n";
      for (int k = 0; k < 40; ++k) {
        const double t = 0.01 * k;
        out << t << ",0,0," << share * 0.9 * (1000.0 + k) << ",0";
        if (lagged) out << "," << 1000.0 + k;
        out << "\n";
      }
    }
    const SimResult r = coupled_run_channels((dir / "series.csv").string(), prog);
    ASSERT_EQ(r.channels.at("P4").size(), 40u);
    for (int k = 0; k < 40; ++k) {
      const double t = 0.01 * k;
      EXPECT_DOUBLE_EQ(r.channels.at("F4")[static_cast<std::size_t>(k)], 0.9 * (1000.0 + k));
      const double expected = pa_per_N * (lagged ? 1000.0 + k : prog.force(t)[1]);
      EXPECT_NEAR(r.channels.at("P4")[static_cast<std::size_t>(k)], expected, 1e-9 * std::abs(expected) + 1e-9) << "t = " << t;
    }
  }
  fs::remove_all(dir);
}

// A run with sleepers 3 and 5 flexible too gives the log their actuators' forces (the whole
// actuator's, from a half-width run too) and their settlement transducers, zeroed at the start.
TEST(Confirm, TheNeighboursChannelsComeFromTheirSleepers) {
  const json program = json::parse(read_file(std::string(BEDTWIN_SOURCE_DIR) + "/examples/programs/bench-coupled-40kN.json"));
  const loading::LoadingProgram prog = loading::parse_loading(program["loading"], "loading");
  const fs::path dir = fs::temp_directory_path() / ("bedtwin-confirm-neighbours-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  write_file_atomic((dir / "summary.json").string(), json{{"load_share", 0.5}}.dump());
  {
    std::ofstream out(dir / "series.csv");
    out << "time_s,sleeper_settlement_m,sleeper_acceleration_m/s^2,actuator_load_N,bed_reaction_N,"
           "sleeper3_settlement_m,sleeper3_acceleration_m/s^2,sleeper3_load_N,sleeper3_reaction_N,sleeper3_contacts,"
           "sleeper5_settlement_m,sleeper5_acceleration_m/s^2,sleeper5_load_N,sleeper5_reaction_N,sleeper5_contacts\n";
    for (int k = 0; k < 20; ++k)
      out << 0.01 * k << ",0,0,100,0," << 1e-4 * (1 + k) << ",0," << 10.0 * k << ",0,3," << 2e-4 * (1 + k) << ",0," << 20.0 * k << ",0,4\n";
  }
  const SimResult r = coupled_run_channels((dir / "series.csv").string(), prog);
  for (const char* c : {"F3", "F5", "set_s3", "set_s5"}) ASSERT_EQ(r.channels.count(c), 1u) << c;
  for (int k = 0; k < 20; ++k) {
    const auto i = static_cast<std::size_t>(k);
    EXPECT_DOUBLE_EQ(r.channels.at("F3")[i], 20.0 * k);  // half an actuator on the half-width bed
    EXPECT_DOUBLE_EQ(r.channels.at("F5")[i], 40.0 * k);
    EXPECT_NEAR(r.channels.at("set_s3")[i], 1e-4 * k, 1e-15);
    EXPECT_NEAR(r.channels.at("set_s5")[i], 2e-4 * k, 1e-15);
  }
  EXPECT_EQ(r.quantity.at("set_s5"), "settlement");
  fs::remove_all(dir);
}

// A calibration gain goes into the scene (on top of a gain it has), a subgrade under the bed's
// base, the sensor-side causes go to the readings, and a cause the coupled scene cannot carry is refused by name.
TEST(Confirm, TheSceneCarriesWhatItCanAndRefusesTheRest) {
  json scene = tiny_scene();
  scene["load"]["gain"] = 1.1;
  Extensions e;
  e.calibration = true, e.calibration_gain = 1.2, e.calibration_load_exponent = 1.3;
  e.mount = true, e.mount_f = 300.0, e.mount_zeta = 0.05;
  Extensions sensors;
  json changes;
  const json s = scene_with_extension(scene, e, sensors, changes);
  EXPECT_NEAR(s["load"]["gain"].get<double>(), 1.32, 1e-12);
  EXPECT_NEAR(changes["load.gain"]["from"].get<double>(), 1.1, 1e-12);
  EXPECT_TRUE(sensors.mount);
  EXPECT_EQ(sensors.mount_f, 300.0);
  EXPECT_FALSE(sensors.calibration);  // the gain acts in the scene, not again on the readings
  EXPECT_EQ(s["bed"], scene["bed"]);   // nothing else changed
  EXPECT_EQ(s["sleeper"], scene["sleeper"]);
  EXPECT_FALSE(s.contains("subgrade"));
  // A subgrade goes under the bed's base with the fitted values, per sleeper.
  Extensions sg;
  sg.subgrade = true, sg.subgrade_k = 80e6, sg.subgrade_c = 40e3, sg.subgrade_mass = 500.0;
  const json with_subgrade = scene_with_extension(scene, sg, sensors, changes);
  EXPECT_EQ(with_subgrade["subgrade"], (json{{"stiffness", 80e6}, {"damping", 40e3}, {"mass", 500.0}}));
  EXPECT_EQ(changes["subgrade"]["cause"], "subgrade");
  EXPECT_EQ(with_subgrade["bed"], scene["bed"]);
  // An actuator lag becomes the scene's load.lag, in seconds.
  Extensions act;
  act.actuator = true, act.actuator_tau = 0.031;
  const json with_lag = scene_with_extension(scene, act, sensors, changes);
  EXPECT_EQ(with_lag["load"]["lag"].get<double>(), 0.031);
  EXPECT_EQ(changes["load.lag"]["cause"], "actuator_dynamics");
  EXPECT_EQ(changes["load.lag"]["from"].get<double>(), 0.0);
  EXPECT_EQ(with_lag["load"]["gain"], scene["load"]["gain"]);
  EXPECT_EQ(with_lag["bed"], scene["bed"]);
  for (const char* cause : {"breakage", "usp_viscoelastic", "hanging_sleeper"}) {
    Extensions x;
    x.breakage = std::string(cause) == "breakage";
    x.usp_viscoelastic = std::string(cause) == "usp_viscoelastic";
    x.hanging = std::string(cause) == "hanging_sleeper";
    try {
      scene_with_extension(scene, x, sensors, changes);
      ADD_FAILURE() << cause << " accepted";
    } catch (const std::invalid_argument& err) {
      EXPECT_NE(std::string(err.what()).find(cause), std::string::npos) << err.what();
    }
  }
}

// A hanging sleeper goes into a scene on a saved bed with rails as the gap under that sleeper,
// found by the study's number among the flexible ones (bed.gaps in the order of bed.sleepers);
// without rails, or when the sleeper is not flexible there, it is refused naming why.
TEST(Confirm, AHangingSleeperHangsFromTheScenesRails) {
  const fs::path dir = fs::temp_directory_path() / ("bedtwin-confirm-hang-" + std::to_string(::getpid()));
  fs::create_directories(dir / "bed");
  write_file_atomic((dir / "bed" / "bed.json").string(), json{{"options", {{"preset", "bench3"}}}}.dump());
  json scene = tiny_scene();
  scene["bed"] = {{"saved", "bed"}, {"sleepers", {2, 1, 3}}};
  scene["rails"] = json::object();
  Extensions e, sensors;
  e.hanging = true, e.hanging_sleeper = 5, e.hanging_gap = 0.0012;
  json changes;
  const json s = scene_with_extension(scene, e, sensors, changes, dir.string());
  EXPECT_EQ(s["bed"]["gaps"], (json{0.0, 0.0, 0.0012}));  // bench3's third sleeper is the study's 5
  EXPECT_EQ(changes["bed.gaps"]["cause"], "hanging_sleeper");
  EXPECT_TRUE(changes["bed.gaps"]["from"].is_null());
  EXPECT_EQ(s["rails"], scene["rails"]);
  e.hanging_sleeper = 4;
  scene["bed"]["gaps"] = {0.0, 0.0003, 0.0};
  EXPECT_EQ(scene_with_extension(scene, e, sensors, changes, dir.string())["bed"]["gaps"], (json{0.0012, 0.0003, 0.0}));
  const auto refused = [&](json sc, const char* why, const std::string& from = "") {
    try {
      scene_with_extension(sc, e, sensors, changes, from.empty() ? dir.string() : from);
      ADD_FAILURE() << "accepted: " << sc["bed"].dump();
    } catch (const std::invalid_argument& err) {
      EXPECT_NE(std::string(err.what()).find(why), std::string::npos) << err.what();
    }
  };
  json no_rails = scene;
  no_rails.erase("rails");
  refused(no_rails, "rails");
  json only_three = scene;
  only_three["bed"] = {{"saved", "bed"}, {"sleepers", {1}}};
  refused(only_three, "sleeper 4 is not one of its flexible sleepers");
  refused(scene, "no readable bed.json", (dir / "elsewhere").string());
  fs::remove_all(dir);
}

// Nothing to confirm, or a base run of another scene: refused before anything runs, naming why;
// the given base run is left as it was.
TEST(Confirm, RefusesABaseRunOfAnotherSceneAndAnEmptyExtension) {
  const BenchLog log = read_bench_log(std::string(BEDTWIN_SOURCE_DIR) + "/examples/bench-logs/coupled-run-b");
  const json scene = tiny_scene();
  const fs::path dir = fs::temp_directory_path() / ("bedtwin-confirm-refuse-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  ConfirmOptions o;
  o.out_dir = (dir / "out").string();
  try {
    confirm_in_coupled_model(log, json(), Extensions{}, scene, BEDTWIN_SOURCE_DIR, o);
    ADD_FAILURE() << "an empty extension was confirmed";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("no cause"), std::string::npos) << e.what();
  }
  const fs::path other = dir / "other";
  fs::create_directories(other);
  write_file_atomic((other / "summary.json").string(), json{{"name", "another-scene"}}.dump());
  write_file_atomic((other / "series.csv").string(), "time_s\n");
  o.base_run = other.string();
  Extensions e;
  e.calibration = true, e.calibration_gain = 1.2;
  try {
    confirm_in_coupled_model(log, json(), e, scene, BEDTWIN_SOURCE_DIR, o);
    ADD_FAILURE() << "a base run of another scene was used";
  } catch (const std::invalid_argument& err) {
    EXPECT_NE(std::string(err.what()).find("another-scene"), std::string::npos) << err.what();
  }
  EXPECT_EQ(read_file((other / "series.csv").string()), "time_s\n");
  EXPECT_FALSE(fs::exists(dir / "out" / "extended"));
  fs::remove_all(dir);
}

// A scene on a saved bed names a folder; a bed rebuilt in that folder is another bed. A base run
// given on the old bed is refused, naming both; confirm's own finished base run on it is not
// reused (here the rerun then fails on the stand-in bed, which shows it was attempted), while
// on the bed it ran on it is reused as it stands.
TEST(Confirm, ARunOnASavedBedThatWasRebuiltSinceIsNotTakenForIt) {
  const std::string src = BEDTWIN_SOURCE_DIR;
  const BenchLog log = read_bench_log(src + "/examples/bench-logs/coupled-run-b");
  const fs::path dir = fs::temp_directory_path() / ("bedtwin-confirm-bed-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "bed");
  write_file_atomic((dir / "bed" / "bed.json").string(), "{\"built\": 1}\n");
  const std::string hash = probes::fnv1a_hex(read_file((dir / "bed" / "bed.json").string()));
  json scene = json::parse(read_file(src + "/tests/data/confirm/base/scene.json"));
  scene["bed"] = {{"saved", (dir / "bed").string()}, {"sleeper", 4}};
  json sum = json::parse(read_file(src + "/tests/data/confirm/base/summary.json"));
  sum["saved_bed"] = {{"folder", (dir / "bed").string()}, {"bed_json_hash", hash}};
  auto make_run = [&](const fs::path& run) {
    fs::create_directories(run);
    fs::copy_file(src + "/tests/data/confirm/base/series.csv", run / "series.csv");
    write_file_atomic((run / "scene.json").string(), scene.dump(2) + "\n");
    write_file_atomic((run / "summary.json").string(), sum.dump(2));
    write_file_atomic((run / "saved-bed.hash").string(), hash);
  };
  make_run(dir / "given");
  make_run(dir / "out" / "base");
  Extensions d;  // a sensor-side cause: scored on the base run, no new run
  d.drift = true, d.drift_channel = "set_s4", d.drift_rate = 20e-6, d.drift_t0 = 0.0;
  ConfirmOptions o;
  o.out_dir = (dir / "given-out").string();
  o.base_run = (dir / "given").string();
  EXPECT_NO_THROW(confirm_in_coupled_model(log, json(), d, scene, src, o));
  ConfirmOptions own;
  own.out_dir = (dir / "out").string();
  bool ran = false;
  own.on_progress = [&](const std::string&, std::int64_t, std::int64_t, double, const char*) { ran = true; };
  own.should_stop = [&] { return true; };
  EXPECT_NO_THROW(confirm_in_coupled_model(log, json(), d, scene, src, own));
  EXPECT_FALSE(ran);

  // A bed that cannot be read (moved, or a relative path from elsewhere) is refused before any
  // run folder is touched.
  fs::rename(dir / "bed" / "bed.json", dir / "bed" / "bed.json.away");
  for (const ConfirmOptions* opts : {&o, &own}) {
    try {
      confirm_in_coupled_model(log, json(), d, scene, src, *opts);
      ADD_FAILURE() << "a scene whose saved bed cannot be read was confirmed";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("no readable bed.json"), std::string::npos) << e.what();
    }
  }
  EXPECT_TRUE(fs::exists(dir / "out" / "base" / "summary.json"));
  EXPECT_EQ(read_file((dir / "out" / "base" / "saved-bed.hash").string()), hash);
  fs::rename(dir / "bed" / "bed.json.away", dir / "bed" / "bed.json");
  // A run of confirm from before saved-bed.hash was kept: judged by its summary's hash.
  fs::remove(dir / "out" / "base" / "saved-bed.hash");
  EXPECT_NO_THROW(confirm_in_coupled_model(log, json(), d, scene, src, own));
  EXPECT_FALSE(ran);

  write_file_atomic((dir / "bed" / "bed.json").string(), "{\"built\": 2}\n");  // rebuilt
  try {
    confirm_in_coupled_model(log, json(), d, scene, src, o);
    ADD_FAILURE() << "a base run on the bed as it was was taken for the bed as it is";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("bed.json differs"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(hash), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::exists(dir / "given" / "summary.json"));  // the given run is left as it was
  EXPECT_ANY_THROW(confirm_in_coupled_model(log, json(), d, scene, src, own));
  EXPECT_FALSE(fs::exists(dir / "out" / "base" / "summary.json"));
  EXPECT_NE(read_file((dir / "out" / "base" / "saved-bed.hash").string()), hash);
  fs::remove_all(dir);
}

// The confirmation of examples/bench-logs/coupled-run-b (the coupled run whose actuator
// delivered 0.85× the command) from its two coupled runs (tests/data/confirm: the scene as it is,
// the clean log's own run, and with load.gain = the fitted 0.8492, as `bedtwin confirm` made it):
// found finished, they are not run again, and the coupled model's held-out NRMSE is scored before
// and after. Measured: the force channel's residual goes (0.296 → 0.013), the acceleration's too
// (4.20 → 0.46), the overall held-out NRMSE falls by 82 %; the settlement does not improve (0.51 →
// 0.63): at nearly the same load the two coupled runs settled 17.8 and 19.3 mm, the scatter of
// the granular bed itself (docs/diagnosis.md).
TEST(Confirm, TheCoupledRunWithTheFittedGainRemovesTheForceResidual) {
  const std::string src = BEDTWIN_SOURCE_DIR;
  const BenchLog log = read_bench_log(src + "/examples/bench-logs/coupled-run-b");
  const json scene = json::parse(read_file(src + "/examples/coupled/sleeper-on-clumps-8-cycles.json"));
  const fs::path out = fs::temp_directory_path() / ("bedtwin-confirm-b-" + std::to_string(::getpid()));
  fs::remove_all(out);
  fs::create_directories(out);
  fs::copy(src + "/tests/data/confirm", out, fs::copy_options::recursive);
  const json ext_scene = json::parse(read_file((out / "extended" / "scene.json").string()));
  Extensions e;
  e.calibration = true, e.calibration_gain = ext_scene["load"]["gain"].get<double>(), e.calibration_load_exponent = 0.3;
  ConfirmOptions o;
  o.out_dir = out.string();
  // A run that starts again is a failure; it is stopped at once rather than run for half an hour.
  bool ran = false;
  o.on_progress = [&](const std::string& run, std::int64_t, std::int64_t, double, const char*) {
    if (!ran) ADD_FAILURE() << "the " << run << " run ran again";
    ran = true;
  };
  o.should_stop = [&] { return ran; };
  ConfirmResult r;
  ASSERT_NO_THROW(r = confirm_in_coupled_model(log, json(), e, scene, src, o));
  EXPECT_TRUE(r.reran);
  EXPECT_GT(r.before.at("F4"), 0.2);
  EXPECT_LT(r.after.at("F4"), 0.03);
  EXPECT_LT(r.after.at("acc_s4"), 0.5 * r.before.at("acc_s4"));
  EXPECT_GT(r.reduction(), 0.5);
  EXPECT_TRUE(r.warnings.empty()) << r.warnings.front();  // the sprung pad's exchange is sound
  EXPECT_TRUE(fs::exists(out / "confirm.json"));

  // A sensor-side cause on a given base run: no new run, the readings changed, OUT made.
  Extensions d;
  d.drift = true, d.drift_channel = "set_s4", d.drift_rate = 20e-6, d.drift_t0 = 0.0;
  ConfirmOptions od;
  od.out_dir = (out / "drift").string();
  od.base_run = (out / "base").string();
  const ConfirmResult rd = confirm_in_coupled_model(log, json(), d, scene, src, od);
  EXPECT_FALSE(rd.reran);
  EXPECT_EQ(rd.extended_run, rd.base_run);
  EXPECT_EQ(rd.before.at("F4"), rd.after.at("F4"));
  EXPECT_NE(rd.before.at("set_s4"), rd.after.at("set_s4"));
  EXPECT_TRUE(fs::exists(out / "drift" / "confirm.json"));
  // The extended run is not a base run of the scene as it is.
  od.base_run = (out / "extended").string();
  EXPECT_THROW(confirm_in_coupled_model(log, json(), d, scene, src, od), std::invalid_argument);
  fs::remove_all(out);
}

// An ambiguous verdict is tried in the coupled model: each candidate the scene carries is run
// in it (here found finished: the stored run with the fitted gain), one it cannot carry is
// listed with why and nothing is run for it, and the coupled model supports the candidate that
// brings it nearest the log. With no candidate carried, nothing runs and none is supported.
TEST(Confirm, AnAmbiguousVerdictIsTriedInTheCoupledModel) {
  const std::string src = BEDTWIN_SOURCE_DIR;
  const BenchLog log = read_bench_log(src + "/examples/bench-logs/coupled-run-b");
  const json scene = json::parse(read_file(src + "/examples/coupled/sleeper-on-clumps-8-cycles.json"));
  const fs::path out = fs::temp_directory_path() / ("bedtwin-confirm-ambiguous-" + std::to_string(::getpid()));
  fs::remove_all(out);
  fs::create_directories(out / "load_calibration");
  fs::copy(src + "/tests/data/confirm/base", out / "base", fs::copy_options::recursive);
  fs::copy(src + "/tests/data/confirm/extended", out / "load_calibration" / "extended", fs::copy_options::recursive);
  const json ext_scene = json::parse(read_file((out / "load_calibration" / "extended" / "scene.json").string()));
  Extensions gain, gap;
  gain.calibration = true, gain.calibration_gain = ext_scene["load"]["gain"].get<double>(), gain.calibration_load_exponent = 0.3;
  gap.hanging = true, gap.hanging_sleeper = 4, gap.hanging_gap = 2e-3;
  ConfirmOptions o;
  o.out_dir = out.string();
  o.base_run = (out / "base").string();
  bool ran = false;
  o.on_progress = [&](const std::string& run, std::int64_t, std::int64_t, double, const char*) {
    if (!ran) ADD_FAILURE() << "the " << run << " run ran again";
    ran = true;
  };
  o.should_stop = [&] { return ran; };
  CandidatesConfirmation r;
  ASSERT_NO_THROW(r = confirm_candidates(log, json(), {{"hanging_sleeper", gap}, {"load_calibration", gain}}, scene, src, o));
  ASSERT_EQ(r.candidates.size(), 2u);
  EXPECT_FALSE(r.candidates[0].carried);
  EXPECT_NE(r.candidates[0].why_not.find("hanging_sleeper"), std::string::npos) << r.candidates[0].why_not;
  EXPECT_FALSE(fs::exists(out / "hanging_sleeper"));
  ASSERT_TRUE(r.candidates[1].carried);
  EXPECT_GT(r.candidates[1].result.reduction(), 0.5);
  EXPECT_LT(r.candidates[1].result.after.at("F4"), 0.03);
  EXPECT_EQ(r.supported, "load_calibration");
  const json written = json::parse(read_file((out / "confirm.json").string()));
  EXPECT_EQ(written["supported"], "load_calibration");
  EXPECT_EQ(written["candidates"][0]["carried"], false);
  EXPECT_EQ(written["base_run"], (out / "base").string());
  // A carried candidate whose run fails is that candidate's result (here a gain the scene
  // refuses, 40 × 0.85 beyond load.gain's 10); the others are still tried and scored.
  Extensions overload = gain;
  overload.calibration_gain = 40.0;
  o.out_dir = (out / "failing").string();
  fs::create_directories(out / "failing" / "load_calibration");
  fs::copy(src + "/tests/data/confirm/extended", out / "failing" / "load_calibration" / "extended", fs::copy_options::recursive);
  const CandidatesConfirmation f =
      confirm_candidates(log, json(), {{"subgrade", overload}, {"load_calibration", gain}}, scene, src, o);
  EXPECT_TRUE(f.candidates[0].carried);
  EXPECT_NE(f.candidates[0].error.find("load.gain"), std::string::npos) << f.candidates[0].error;
  EXPECT_TRUE(f.candidates[1].error.empty()) << f.candidates[1].error;
  EXPECT_EQ(f.supported, "load_calibration");
  EXPECT_NE(json::parse(read_file((out / "failing" / "confirm.json").string()))["candidates"][0]["error"].get<std::string>().find("load.gain"),
            std::string::npos);
  // What the candidates share is not a candidate's error: a given base run that is not a
  // finished run of the scene is refused as before.
  ConfirmOptions bad_base = o;
  bad_base.out_dir = (out / "bad-base").string();
  bad_base.base_run = (out / "no-such-run").string();
  EXPECT_THROW(confirm_candidates(log, json(), {{"load_calibration", gain}}, scene, src, bad_base), std::invalid_argument);
  // The same name twice (one folder each) is refused before anything runs.
  EXPECT_THROW(confirm_candidates(log, json(), {{"load_calibration", gain}, {"load_calibration", gain}}, scene, src, o),
               std::invalid_argument);
  // Neither carried: nothing runs, none supported.
  Extensions breakage;
  breakage.breakage = true;
  o.out_dir = (out / "none").string();
  const CandidatesConfirmation n = confirm_candidates(log, json(), {{"hanging_sleeper", gap}, {"breakage", breakage}}, scene, src, o);
  EXPECT_TRUE(n.supported.empty());
  EXPECT_FALSE(n.candidates[0].carried || n.candidates[1].carried);
  EXPECT_TRUE(json::parse(read_file((out / "none" / "confirm.json").string()))["supported"].is_null());
  fs::remove_all(out);
}

// A coupled run whose two interface works are far apart (the exchange chattered: the bonded hex8
// pad on this bed, works −2 612 J and −755 J) is still scored, but the result says so, naming the
// run and the figure; a summary written before summaries carried warnings is judged by its works.
TEST(Confirm, WarnsOfARunWhoseExchangeChattered) {
  const std::string src = BEDTWIN_SOURCE_DIR;
  const BenchLog log = read_bench_log(src + "/examples/bench-logs/coupled-run-b");
  const json scene = json::parse(read_file(src + "/examples/coupled/sleeper-on-clumps-8-cycles.json"));
  const fs::path dir = fs::temp_directory_path() / ("bedtwin-confirm-warn-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  fs::copy(src + "/tests/data/confirm/base", dir / "base", fs::copy_options::recursive);
  json sum = json::parse(read_file((dir / "base" / "summary.json").string()));
  EXPECT_TRUE(coupling::summary_warnings(sum).empty()) << sum.dump();
  sum.erase("warnings");
  sum["interface_work_dem_J"] = -2612.3, sum["interface_work_fe_J"] = -754.9;
  write_file_atomic((dir / "base" / "summary.json").string(), sum.dump());
  Extensions d;
  d.drift = true, d.drift_channel = "set_s4", d.drift_rate = 20e-6, d.drift_t0 = 0.0;
  ConfirmOptions o;
  o.out_dir = (dir / "out").string();
  o.base_run = (dir / "base").string();
  const ConfirmResult r = confirm_in_coupled_model(log, json(), d, scene, src, o);
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_EQ(r.warnings[0].rfind("base run: the interface works are 71.1 % apart", 0), 0u) << r.warnings[0];  // no exchanged work stored: net
  EXPECT_EQ(json::parse(read_file((dir / "out" / "confirm.json").string()))["warnings"].size(), 1u);
  fs::remove_all(dir);
}

// The warning is judged against the work exchanged both ways, not the net works alone, which
// loading and unloading cancel: measured, the bonded pad on the 900-clump bed (net −2 612 J and
// −755 J of 3 400 J exchanged: chatter) warns; the demo's small bed (−0.276 J and −0.336 J of
// 1.09 J exchanged, 18 % apart net, the same settlement and acceleration with either pad) does
// not. A stored list is taken as it is; a trimmed summary with the net mismatch only is judged by
// it; a work that is not finite (null in JSON) warns.
TEST(Confirm, AChatteringExchangeIsJudgedByTheWorkExchanged) {
  coupling::CoupledSummary s;
  s.work_dem = -2612.3, s.work_fe = -754.9, s.work_exchanged = 3400.0;
  ASSERT_EQ(s.warnings().size(), 1u);
  EXPECT_NEAR(s.interface_exchange_error(), 1857.4 / 3400.0, 1e-12);
  EXPECT_NE(s.warnings()[0].find("54.6 % apart"), std::string::npos) << s.warnings()[0];
  EXPECT_EQ(s.to_json()["warnings"].size(), 1u);
  s.work_dem = -0.276, s.work_fe = -0.336, s.work_exchanged = 1.09;
  EXPECT_GT(s.interface_mismatch(), 0.15);
  EXPECT_TRUE(s.warnings().empty());
  EXPECT_TRUE(s.to_json()["warnings"].empty());
  EXPECT_EQ(coupling::summary_warnings(json{{"warnings", {"stored"}}, {"interface_work_mismatch", 0.0}}), std::vector<std::string>{"stored"});
  EXPECT_EQ(coupling::summary_warnings(json{{"interface_work_mismatch", 0.711}}).size(), 1u);
  EXPECT_TRUE(coupling::summary_warnings(json{{"interface_work_mismatch", 0.02}}).empty());
  EXPECT_EQ(coupling::summary_warnings(json{{"interface_work_dem_J", nullptr}, {"interface_work_fe_J", -1.0}}).size(), 1u);
}

}  // namespace
}  // namespace bedtwin::analysis
