// The report of the study's cases (solver/paper): its findings decided from the cases' figures.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "solver/bed/builder.h"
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
  void add(double p, bool usp, double settlement_mm, double contacts_mean, std::array<double, 3> points, double mismatch = 0.01) {
    const fs::path dir = root / "out" / "cases" / (std::to_string(static_cast<int>(p)) + (usp ? "-usp" : "-none"));
    fs::create_directories(dir / "output");
    json pts = json::array();
    const char* names[] = {"2", "3", "4"};
    const double depths[] = {0.05, 0.2, 0.35};
    for (int k = 0; k < 3; ++k) pts.push_back({{"point", names[k]}, {"depth_m", depths[k]}, {"peak_acceleration_m_s2", points[k]}});
    const json s{{"final_settlement_m", 1e-3 * settlement_mm}, {"sleeper_contacts", {{"max", contacts_mean + 5}, {"mean", contacts_mean}}},
                 {"peak_acceleration_after_m_s2", 1.0}, {"points", pts}, {"interface_work_mismatch", mismatch}};
    std::ofstream(dir / "output" / "summary.json") << s.dump();
    std::ofstream(dir / "output" / "series.csv") << "time_s,sleeper_settlement_m,sleeper_contacts\n0,0,0\n0.5," << 1e-3 * settlement_mm << ","
                                                 << contacts_mean << "\n";
    cases.push_back({{"name", dir.filename().string()}, {"pressure_MPa", p}, {"usp", usp}, {"dir", dir.string()}, {"summary", s}});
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
}

TEST(Paper, FindingsAreDecidedFromTheCasesFigures) {
  FakeCases fc("findings");
  // Settlement ∝ F^2.5 (the study's sensitivity), 20 % lower with the pad; more contacts with
  // it; accelerations falling with depth.
  for (double p : {15.0, 20.0, 25.0}) {
    const double s = 4.55 * std::pow(axle_weight(p) / axle_weight(20), 2.5);
    fc.add(p, false, s, 30, {3, 2, 1});
    fc.add(p, true, 0.8 * s, 31, {2.5, 1.5, 0.5});
  }
  const json r = paper::write_paper_report(fc.o, fc.cases);
  ASSERT_EQ(r["findings"].size(), 4u);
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
  // the deepest point moving most in one case, and the exchange chattering in one.
  for (double p : {15.0, 20.0, 25.0}) {
    const double s = axle_weight(p) / axle_weight(20);
    fc.add(p, false, s, 30, {3, 2, p == 25 ? 4.0 : 1.0});
    fc.add(p, true, p == 20 ? 1.1 * s : 0.9 * s, p == 15 ? 29 : 31, {2.5, 1.5, 0.5}, p == 25 ? 0.3 : 0.01);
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
