// The report of the study's cases (solver/paper): its findings decided from the cases' figures.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "solver/bed/builder.h"
#include "solver/common/atomic_file.h"
#include "solver/paper/paper.h"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace bedtwin;

namespace {

// A bed folder with only bed.json (the report reads no more) and one case folder per pressure
// and pad, whose summary and series carry the given figures.
struct FakeCases {
  fs::path root;
  json cases = json::array();
  paper::PaperOptions o;

  explicit FakeCases(const std::string& name) : root(fs::temp_directory_path() / ("bedtwin-paper-" + name)) {
    fs::remove_all(root);
    fs::create_directories(root / "bed");
    const json bed{{"options", bed::to_json(bed::BedBuildOptions{})},
                   {"report", {{"preset", "slice"}, {"stones", 100}, {"spheres", 800}, {"preload_cycles", 0.0},
                               {"after_compaction", {{"void_ratio_spheres", 0.5}}}}}};
    std::ofstream(root / "bed" / "bed.json") << bed.dump();
    o.bed_dir = (root / "bed").string();
    o.out_dir = (root / "out").string();
  }
  void add(double p, bool usp, double settlement_mm, double contacts_mean, std::array<double, 3> points, double mismatch = 0.01,
           std::vector<double> layers = {}, int replica = 0) {
    const fs::path base = replica ? root / "out" / "replicas" / std::to_string(replica) : root / "out";
    const fs::path dir = base / "cases" / (std::to_string(static_cast<int>(p)) + (usp ? "-usp" : "-none"));
    fs::create_directories(dir / "output");
    json pts = json::array();
    const char* names[] = {"2", "3", "4"};
    const double depths[] = {0.05, 0.2, 0.35};
    for (int k = 0; k < 3; ++k) pts.push_back({{"point", names[k]}, {"depth_m", depths[k]}, {"peak_acceleration_m_s2", points[k]}});
    json s{{"final_settlement_m", 1e-3 * settlement_mm}, {"sleeper_contacts", {{"max", contacts_mean + 5}, {"mean", contacts_mean}}},
           {"peak_acceleration_after_m_s2", 1.0}, {"points", pts}, {"interface_work_mismatch", mismatch}};
    if (!layers.empty()) {
      json ls = json::array();
      for (std::size_t k = 0; k < layers.size(); ++k) ls.push_back({{"depth_mm", {50.0 * k, 50.0 * (k + 1)}}, {"contacts", 10}, {"mean_N", layers[k]}, {"max_N", 2 * layers[k]}});
      s["forces_by_depth_at_peak_load"] = {{"time_s", 0.05}, {"load_N", 1e5}, {"layers", ls}};
    }
    std::ofstream(dir / "output" / "summary.json") << s.dump();
    std::ofstream(dir / "output" / "series.csv") << "time_s,sleeper_settlement_m,sleeper_contacts\n0,0,0\n0.5," << 1e-3 * settlement_mm << ","
                                                 << contacts_mean << "\n";
    cases.push_back({{"name", dir.filename().string()}, {"pressure_MPa", p}, {"usp", usp}, {"dir", dir.string()}, {"summary", s}, {"replica", replica}});
  }
  ~FakeCases() { fs::remove_all(root); }
};

std::string read_text(const fs::path& p) {
  std::ifstream in(p);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

double axle_weight(double p) { return 9.80665e3 * (p == 15 ? 18.8 : p == 20 ? 25.0 : 31.0); }

}  // namespace

TEST(Paper, TheLoadFactorIsOneOnTheSlicePresetAndFollowsAreaAndStiffness) {
  bed::BedBuildOptions o;
  EXPECT_NEAR(paper::load_scale(bed::to_json(o)), 1.0, 1e-12);
  o.section.sleeper_length = 1.3;
  o.ballast.youngs_modulus = 1e8;
  EXPECT_NEAR(paper::load_scale(bed::to_json(o)), 0.5 * 0.2, 1e-12);
  // Stones stiffer than 0.5 GPa carry the study's load on the study's sleeper, no more.
  o.ballast.youngs_modulus = 5e9;
  EXPECT_NEAR(paper::load_scale(bed::to_json(o)), 0.5, 1e-12);
}

TEST(Paper, FindingsAreDecidedFromTheCasesFigures) {
  FakeCases fc("findings");
  // Settlement ∝ F^2.5 (the study's sensitivity), 20 % lower with the pad; more contacts with
  // it; accelerations falling with depth, growing with load, lower with the pad; contact forces
  // under the sleeper falling with depth and lower with the pad.
  for (double p : {15.0, 20.0, 25.0}) {
    const double s = 4.55 * std::pow(axle_weight(p) / axle_weight(20), 2.5), k = p / 20;
    fc.add(p, false, s, 30, {3 * k, 2 * k, 1 * k}, 0.01, {900 * k, 500 * k, 300 * k});
    fc.add(p, true, 0.8 * s, 31, {2.5 * k, 1.5 * k, 0.5 * k}, 0.01, {700 * k, 450 * k, 300 * k});
  }
  const json r = paper::write_paper_report(fc.o, fc.cases);
  ASSERT_EQ(r["findings"].size(), 8u);
  EXPECT_NEAR(r["findings"][7]["per_pressure_force"][1]["change_percent"].get<double>(), -100.0 * 2 / 9, 1e-9);
  EXPECT_NE(read_text(fs::path(fc.o.out_dir) / "report.md").find("## Contact forces under sleeper 4 by depth"), std::string::npos);
  for (const auto& f : r["findings"]) EXPECT_TRUE(f["reproduced"].get<bool>()) << f.dump();
  EXPECT_NEAR(r["findings"][3]["exponent"].get<double>(), 2.5, 1e-9);
  EXPECT_TRUE(r["sound"].get<bool>());
  EXPECT_NEAR(r["findings"][0]["per_pressure"][1]["reduction_percent"].get<double>(), 20.0, 1e-9);
  EXPECT_TRUE(fs::exists(fs::path(fc.o.out_dir) / "plots" / "settlement.png"));
  EXPECT_TRUE(fs::exists(fs::path(fc.o.out_dir) / "report.md"));
}

TEST(Paper, AFindingThatFailsAnywhereIsNotReproduced) {
  FakeCases fc("fails");
  // Linear settlement, the pad raising it at one pressure, fewer contacts with the pad at one,
  // the deepest point moving most in one case, the pad raising most point peaks, the peaks
  // at 25 MPa below those at 15 MPa at point 2, and the exchange chattering in one.
  for (double p : {15.0, 20.0, 25.0}) {
    const double s = axle_weight(p) / axle_weight(20);
    fc.add(p, false, s, 30, {p == 25 ? 2.9 : 3.0, 2, p == 25 ? 4.0 : 1.0});
    fc.add(p, true, p == 20 ? 1.1 * s : 0.9 * s, p == 15 ? 29 : 31, {3.5, 1.5, 5.0}, p == 25 ? 0.3 : 0.01);
  }
  const json r = paper::write_paper_report(fc.o, fc.cases);
  EXPECT_FALSE(r["sound"].get<bool>());  // the 25 MPa pad case chattered
  EXPECT_NE(read_text(fs::path(fc.o.out_dir) / "report.md").find("25MPa-usp | 30 % (**chatter"), std::string::npos);
  for (const auto& f : r["findings"]) EXPECT_FALSE(f["reproduced"].get<bool>()) << f.dump();
  EXPECT_NEAR(r["findings"][3]["exponent"].get<double>(), 1.0, 1e-9);
}

TEST(Paper, AMissingCaseIsNamedAndAZeroBaseIsNoRatio) {
  FakeCases fc("missing");
  fc.o.pressures_MPa = {15.0};
  fc.add(15, false, 0.0, 0, {3, 2, 1});
  fc.add(15, true, 1.0, 31, {2.5, 1.5, 0.5});
  const json r = paper::write_paper_report(fc.o, fc.cases);
  EXPECT_TRUE(r["findings"][0]["per_pressure"][0]["reduction_percent"].is_null());
  EXPECT_TRUE(r["findings"][1]["per_pressure"][0]["mean_change_percent"].is_null());
  fc.o.pressures_MPa = {15.0, 20.0};
  try {
    paper::write_paper_report(fc.o, fc.cases);
    FAIL() << "a missing case was not refused";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("no case 20MPa-none"), std::string::npos) << e.what();
  }
}

TEST(Paper, PointAccelerationsAreLowPassedBeforeTheirPeaks) {
  // Each point's series: a 10 Hz response of 3, 2, 1 m/s² (falling with depth) under stone
  // knocks at 400 Hz of 5, 7, 9 m/s² (rising with depth). Low-passed at 50 Hz (4th-order
  // magnitude: 1/(1 + (f/fc)⁴)) the 10 Hz part keeps 99.8 % and the 400 Hz part 0.02 %, so the
  // peaks are the response's to 1 %, and the depth finding follows them, not the knocks.
  FakeCases fc("lowpass");
  fc.o.pressures_MPa = {20.0};
  fc.o.accel_lowpass_Hz = 50;
  const double amp[] = {3, 2, 1}, knock[] = {5, 7, 9};
  for (bool usp : {false, true}) {
    fc.add(20, usp, 1.0, 30, {8, 9, 10});
    fc.cases.back()["summary"]["peaks_after_s"] = 0.2;
    std::ofstream csv(fs::path(fc.cases.back()["dir"].get<std::string>()) / "output" / "series.csv");
    csv << "time_s,sleeper_settlement_m,sleeper_contacts,point2_acceleration_m/s^2,point3_acceleration_m/s^2,point4_acceleration_m/s^2\n";
    for (int i = 0; i <= 1000; ++i) {
      const double t = 1e-3 * i;
      csv << t << ",0.001,30";
      for (int k = 0; k < 3; ++k) csv << "," << amp[k] * std::sin(2 * M_PI * 10 * t) + knock[k] * std::sin(2 * M_PI * 400 * t);
      csv << "\n";
    }
  }
  const json r = paper::write_paper_report(fc.o, fc.cases);
  const json& acc = r["cases"][0]["point_peak_acceleration_m_s2"];
  EXPECT_NEAR(acc["2"].get<double>(), 3.0, 0.03);
  EXPECT_NEAR(acc["3"].get<double>(), 2.0, 0.02);
  EXPECT_NEAR(acc["4"].get<double>(), 1.0, 0.01);
  EXPECT_EQ(r["cases"][0]["point_peak_acceleration_unfiltered_m_s2"]["4"].get<double>(), 10.0);
  EXPECT_TRUE(r["findings"][2]["reproduced"].get<bool>()) << r["findings"][2].dump();
  // One load level: the findings about the load are not tested (not "not reproduced"), and the
  // report says so; the others are decided.
  EXPECT_FALSE(r["findings"][3].value("tested", true)) << r["findings"][3].dump();
  EXPECT_FALSE(r["findings"][5].value("tested", true)) << r["findings"][5].dump();
  EXPECT_TRUE(r["findings"][2].value("tested", true));
  const std::string md = read_file(r["report"].get<std::string>());
  EXPECT_NE(md.find("| settlement grows faster than linearly with load | not tested | one load level"), std::string::npos) << md;
  fc.o.accel_lowpass_Hz = 0;  // unfiltered: the knocks decide
  EXPECT_FALSE(paper::write_paper_report(fc.o, fc.cases)["findings"][2]["reproduced"].get<bool>());
}

TEST(Paper, AFailedCaseIsMarkedAndDecidesNothing) {
  // The 25 MPa case without the pad failed (its run stopped at the overlap guard): the report
  // names it and its error, the run is not sound, and the findings that need it are not
  // reproduced, while the table keeps the other cases' figures.
  FakeCases fc("failed");
  for (double p : {15.0, 20.0, 25.0}) {
    const double s = 4.55 * std::pow(axle_weight(p) / axle_weight(20), 2.5), k = p / 20;
    if (p == 25) fc.cases.push_back({{"name", "25-none"}, {"pressure_MPa", p}, {"usp", false}, {"dir", (fc.root / "x").string()},
                                     {"error", "overlap beyond max_overlap_fraction at step 12"}});
    else fc.add(p, false, s, 30, {3 * k, 2 * k, 1 * k});
    fc.add(p, true, 0.8 * s, 31, {2.5 * k, 1.5 * k, 0.5 * k});
  }
  const json r = paper::write_paper_report(fc.o, fc.cases);
  EXPECT_FALSE(r["sound"].get<bool>());
  EXPECT_FALSE(r["findings"][0]["reproduced"].get<bool>());  // USP lowers settlement: not at 25 MPa
  EXPECT_FALSE(r["findings"][3]["reproduced"].get<bool>());  // the exponent needs all three
  // The acceleration findings hold in the cases that ran, but a failed case decides them false.
  EXPECT_FALSE(r["findings"][2]["reproduced"].get<bool>());
  EXPECT_FALSE(r["findings"][4]["reproduced"].get<bool>());
  EXPECT_FALSE(r["findings"][5]["reproduced"].get<bool>());
  EXPECT_EQ(r["cases"][4]["error"], "overlap beyond max_overlap_fraction at step 12");
  EXPECT_TRUE(r["cases"][4]["settlement_mm"].is_null());
  EXPECT_NEAR(r["cases"][0]["settlement_mm"].get<double>(), 4.55 * std::pow(axle_weight(15) / axle_weight(20), 2.5), 1e-9);
  const std::string md = read_text(fs::path(fc.o.out_dir) / "report.md");
  EXPECT_NE(md.find("25MPa-none | **failed**: overlap beyond max_overlap_fraction at step 12"), std::string::npos);
}

TEST(Paper, SeveralPackingsAreDecidedOnTheirMeans) {
  // Three packings: on the first the pad lowers the contact count, on the other two it raises
  // it by 10 %; the mean (+5.6 %) decides, each bed's own change stays beside it. The settlement
  // and the contacts of each case are the means over the beds, and one chattering bed makes its
  // case unsound.
  FakeCases fc("replicas");
  fc.o.replicas = {(fc.root / "bed-8").string(), (fc.root / "bed-9").string()};
  fc.o.pressures_MPa = {20.0, 25.0};
  for (int k = 0; k < 3; ++k)
    for (double p : {20.0, 25.0}) {
      const double q = p / 20;
      fc.add(p, false, (k + 1) * q, 30, {3 * q, 2 * q, 1 * q}, 0.01, {900, 300}, k);
      fc.add(p, true, 0.9 * (k + 1) * q, k == 0 ? 29 : 33, {2 * q, 1.5 * q, 0.5 * q}, k == 2 && p == 25 ? 0.12 : 0.01, {800, 300}, k);
    }
  const json r = paper::write_paper_report(fc.o, fc.cases);
  EXPECT_EQ(r["beds"], 3);
  ASSERT_EQ(r["cases"].size(), 4u);
  EXPECT_NEAR(r["cases"][0]["settlement_mm"].get<double>(), 2.0, 1e-12);
  EXPECT_NEAR(r["cases"][1]["contacts_mean"].get<double>(), (29.0 + 33 + 33) / 3, 1e-12);
  ASSERT_EQ(r["cases"][1]["per_bed"].size(), 3u);
  EXPECT_NEAR(r["cases"][1]["per_bed"][0]["contacts_mean"].get<double>(), 29.0, 1e-12);
  const json& contacts = r["findings"][1];
  EXPECT_TRUE(contacts["reproduced"].get<bool>()) << contacts.dump();
  EXPECT_NEAR(contacts["per_pressure"][0]["mean_change_percent"].get<double>(), 100.0 * (95.0 / 3 - 30) / 30, 1e-9);
  EXPECT_NEAR(contacts["per_pressure"][0]["per_bed_mean_change_percent"][0].get<double>(), -100.0 / 30, 1e-9);
  EXPECT_NEAR(contacts["per_pressure"][0]["per_bed_mean_change_percent"][2].get<double>(), 10.0, 1e-9);
  EXPECT_NEAR(r["findings"][0]["per_pressure"][1]["reduction_percent"].get<double>(), 10.0, 1e-9);
  // The third bed's 25 MPa pad case chattered (12 %): the case is unsound, though the three
  // beds' mean (4.7 %) is not above the 5 % bound.
  EXPECT_FALSE(r["sound"].get<bool>());
  EXPECT_NEAR(r["cases"][3]["interface_work_mismatch"].get<double>(), 0.12, 1e-12);
  const std::string md = read_text(fs::path(fc.o.out_dir) / "report.md");
  EXPECT_NE(md.find("## Several packings"), std::string::npos);
  EXPECT_NE(md.find("| 20MPa-usp | 0.9 mm, 29 contacts (max 34) | 1.8 mm, 33 contacts (max 38) |"), std::string::npos) << md;
}

TEST(Paper, ACaseFailedOnOnePackingIsFailedInTheMean) {
  FakeCases fc("replica-failed");
  fc.o.replicas = {(fc.root / "bed-8").string()};
  fc.o.pressures_MPa = {20.0};
  fc.add(20, false, 1.0, 30, {3, 2, 1});
  fc.add(20, true, 0.9, 31, {2, 1.5, 0.5});
  fc.add(20, false, 1.2, 30, {3, 2, 1}, 0.01, {}, 1);
  fc.cases.push_back({{"name", "20-usp"}, {"pressure_MPa", 20.0}, {"usp", true}, {"dir", (fc.root / "x").string()},
                      {"error", "overlap beyond max_overlap_fraction at step 12"}, {"replica", 1}});
  const json r = paper::write_paper_report(fc.o, fc.cases);
  EXPECT_EQ(r["cases"][1]["error"], "replica 1: overlap beyond max_overlap_fraction at step 12");
  EXPECT_TRUE(r["cases"][1]["settlement_mm"].is_null());
  EXPECT_NEAR(r["cases"][0]["settlement_mm"].get<double>(), 1.1, 1e-12);
  EXPECT_FALSE(r["findings"][0]["reproduced"].get<bool>());
  const std::string md = read_text(fs::path(fc.o.out_dir) / "report.md");
  EXPECT_NE(md.find("20MPa-usp | **failed**: replica 1: overlap"), std::string::npos) << md;
}

TEST(Paper, ACaseMissingOnOnePackingIsNotAveraged) {
  FakeCases fc("replica-missing");
  fc.o.replicas = {(fc.root / "bed-8").string()};
  fc.o.pressures_MPa = {20.0};
  fc.add(20, false, 1.0, 30, {3, 2, 1});
  fc.add(20, true, 0.9, 31, {2, 1.5, 0.5});
  fc.add(20, false, 1.2, 30, {3, 2, 1}, 0.01, {}, 1);
  const json r = paper::write_paper_report(fc.o, fc.cases);
  EXPECT_EQ(r["cases"][0]["error"], nullptr);
  EXPECT_EQ(r["cases"][1]["error"], "not run on every bed");
  EXPECT_TRUE(r["cases"][1]["contacts_mean"].is_null());
}

TEST(Paper, TheSleepersBaseElementsAreNoLargerThanTheMedianStone) {
  // The suite's mini bed: d50 14.86 mm of its 10/14/20 mm curve; a 0.2 × 0.06 m sleeper base
  // gets 14 × 5 elements (8 × 2 by the sleeper's own rule), the study's bed keeps its 16 along
  // a 2.6 m sleeper only without the rule.
  const json mini = json::parse(read_text(fs::path(BEDTWIN_SOURCE_DIR) / "tests/data/bed/mini-bed.json"));
  const json options = bed::to_json(bed::bed_build_options_from_json(mini, "mini-bed.json"));
  paper::PaperOptions o;
  o.bed_dir = "/nowhere";
  EXPECT_EQ(paper::case_scene(o, options, 20, true)["sleeper"]["mesh"], json::array({14, 5, 2}));
  o.element_d50 = 0;
  EXPECT_EQ(paper::case_scene(o, options, 20, true)["sleeper"]["mesh"], json::array({8, 2, 2}));
  const json study = bed::to_json(bed::BedBuildOptions{});
  EXPECT_EQ(paper::case_scene(o, study, 20, true)["sleeper"]["mesh"], json::array({16, 2, 2}));
  o.element_d50 = 1;  // d50 40.6 mm: 2.6 m / 40.6 mm = 64.1, 0.30 m / 40.6 mm = 7.4
  EXPECT_EQ(paper::case_scene(o, study, 20, true)["sleeper"]["mesh"], json::array({66, 8, 2}));
  o.element_d50 = 0.05;  // 1281 elements along: refused, naming the option
  try {
    paper::case_scene(o, study, 20, true);
    FAIL() << "accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("element_d50 0.05 asks for 1282 × 148 elements"), std::string::npos) << e.what();
  }
}

TEST(Paper, ASprungPadFinerThanHalfAMedianStoneIsRefused) {
  // Measured on the mini bed (d50 14.86 mm, a 0.2 × 0.06 m base): 26 × 8 elements (0.51 of a d50
  // by the geometric mean) ran sound, 32 × 8 (0.46) chattered. The refusal is on the mesh the
  // cases would get: element_d50 0.5 rounds up to 28 × 9 elements (0.46), 0.52 to 26 × 8.
  const json mini = bed::to_json(bed::bed_build_options_from_json(
      json::parse(read_text(fs::path(BEDTWIN_SOURCE_DIR) / "tests/data/bed/mini-bed.json")), "mini-bed.json"));
  paper::PaperOptions o;
  o.element_d50 = 0.5;
  EXPECT_EQ(paper::case_mesh(o, mini), (std::array<int, 2>{28, 9}));
  EXPECT_NE(paper::element_d50_refusal(o, mini).find("element_d50 0.5 meshes the sleeper's base in 28 × 9 elements of 7.14 × 6.67 mm, "
                                                     "smaller than 0.5 of the bed's median stone size (14.9 mm"),
            std::string::npos)
      << paper::element_d50_refusal(o, mini);
  for (double ok : {0.0, 0.52, 1.0}) {
    o.element_d50 = ok;
    EXPECT_EQ(paper::element_d50_refusal(o, mini), "") << ok;
  }
  o.element_d50 = 0.52;
  EXPECT_EQ(paper::case_mesh(o, mini), (std::array<int, 2>{26, 8}));
  o.element_d50 = 0.4;
  o.pad_model = "hex8";  // the bonded pad has no light layer on springs
  EXPECT_EQ(paper::element_d50_refusal(o, mini), "");
  o.element_d50 = 0.001;  // and too many elements is the reason whatever the pad
  EXPECT_NE(paper::element_d50_refusal(o, mini).find("element_d50 0.001 asks for"), std::string::npos) << paper::element_d50_refusal(o, mini);
  // run_paper refuses before any case runs (the fake bed has the study's options: d50 40.6 mm).
  FakeCases fc("pad-too-fine");
  fc.o.element_d50 = 0.4;
  try {
    paper::run_paper(fc.o);
    ADD_FAILURE() << "accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("paper: element_d50 0.4 meshes the sleeper's base in 162 × 19 elements"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(fs::path(fc.o.out_dir) / "cases"));
}

TEST(Paper, AReplicaMustBeAnotherPackingOfTheSameBed) {
  FakeCases fc("replica-refused");
  const json bed = json::parse(read_text(fs::path(fc.o.bed_dir) / "bed.json"));
  auto replica = [&](const std::string& name, json options) {
    const fs::path d = fc.root / name;
    fs::create_directories(d);
    json b = bed;
    b["options"] = std::move(options);
    std::ofstream(d / "bed.json") << b.dump();
    return d.string();
  };
  auto error = [&](std::vector<std::string> replicas) {
    paper::PaperOptions o = fc.o;
    o.replicas = std::move(replicas);
    try {
      paper::run_paper(o);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  json other = bed["options"];
  other["ballast"]["youngs_modulus_Pa"] = 2e8;
  EXPECT_NE(error({replica("stiffer", other)}).find("replica '" + (fc.root / "stiffer").string() + "' was not built with the options"), std::string::npos);
  EXPECT_NE(error({replica("same", bed["options"])}).find("is the same packing"), std::string::npos);
  json seed8 = bed["options"];
  seed8["seed"] = 8;
  const std::string a = replica("seed8", seed8), b = replica("seed8-again", seed8);
  EXPECT_NE(error({a, b}).find("replica '" + b + "' is the same packing as '" + a + "'"), std::string::npos);
  EXPECT_NE(error({(fc.root / "nothing").string()}).find("is not a saved bed"), std::string::npos);
}

TEST(Paper, PackingsStiffenedAlikeAreReplicasWhateverTheStiffeningMeasuredOnEach) {
  // `bed stiffen` records its settings and what it measured on that packing (the sleeper's
  // rise, the energy left, void ratios, wall time); only the settings must match.
  FakeCases fc("replica-stiffened");
  auto stiffened = [&](const std::string& name, int seed, double to_pa, double rise_mm, double wall_s) {
    const fs::path d = fc.root / name;
    fs::create_directories(d);
    json b = json::parse(read_text(fs::path(fc.o.bed_dir) / "bed.json"));
    b["options"]["seed"] = seed;
    b["report"]["stiffening"] = json::array({{{"from_Pa", 1e8}, {"to_Pa", to_pa}, {"ramp_s", 0.05}, {"settle_s", 0.1}, {"stages", 20},
                                              {"time_step_s", {1.6e-5, 1.6e-5 * std::sqrt(1e8 / to_pa)}}, {"sleeper_rise_mm", rise_mm},
                                              {"kinetic_J_per_stone", 1e-3 * rise_mm}, {"void_ratio_spheres", {0.6, 0.6 + rise_mm}},
                                              {"wall_s", wall_s}}});
    std::ofstream(d / "bed.json") << b.dump();
    return d.string();
  };
  const std::string first = stiffened("first", 7, 5e9, 0.44, 29.7);
  const std::string b8 = stiffened("seed8", 8, 5e9, 0.43, 30.5), b9 = stiffened("seed9", 9, 5e9, 0.43, 32.4);
  EXPECT_NO_THROW(paper::check_replicas(first, {b8, b9}));
  const std::string softer = stiffened("softer", 10, 2e9, 0.44, 29.7);
  try {
    paper::check_replicas(first, {b8, softer});
    ADD_FAILURE() << "a packing stiffened to another modulus was taken as a replica";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("replica '" + softer + "' was not built with the options"), std::string::npos) << e.what();
  }
  EXPECT_THROW(paper::check_replicas(fc.o.bed_dir, {b8}), std::invalid_argument);  // stiffened against not
  for (const char* key : {"ramp_s", "settle_s", "stages"}) {  // each setting decides
    json b = json::parse(read_text(fs::path(b9) / "bed.json"));
    b["report"]["stiffening"][0][key] = b["report"]["stiffening"][0][key].get<double>() * 2;
    const fs::path d = fc.root / (std::string("other-") + key);
    fs::create_directories(d);
    std::ofstream(d / "bed.json") << b.dump();
    EXPECT_THROW(paper::check_replicas(first, {d.string()}), std::invalid_argument) << key;
  }
}
