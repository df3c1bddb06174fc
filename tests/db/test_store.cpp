// The run store: schema migrations, idempotent submits, paging, recovery, run files.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "db/run_file.h"
#include "db/store.h"

namespace bedtwin::db {
namespace {

namespace fs = std::filesystem;

class StoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = fs::temp_directory_path() / ("bedtwin-store-" + std::to_string(::getpid()) + "-" +
                                       ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir);
    fs::create_directories(dir);
    path = (dir / "t.sqlite").string();
  }
  void TearDown() override { fs::remove_all(dir); }
  fs::path dir;
  std::string path;
};

TEST_F(StoreTest, MigratesAndRefusesNewerSchema) {
  {
    Store s(path);
    EXPECT_EQ(s.schema_version(), kSchemaVersion);
    EXPECT_EQ(s.integrity_check(), "ok");
    s.connection().exec("PRAGMA user_version=99");
  }
  try {
    Store s(path);
    FAIL() << "a newer schema was accepted";
  } catch (const DbError& e) {
    EXPECT_NE(std::string(e.what()).find("schema version 99"), std::string::npos) << e.what();
  }
}

TEST_F(StoreTest, RefusesATableShapeThatDoesNotMatchItsVersion) {
  // A file at the current version but with a table from before a column existed (a
  // development build's file): refused at open, naming table and column; the file unchanged.
  {
    Store s(path);
    s.submit(R"({"p":1})", "kept", "dem", 10, std::nullopt, "local");
    s.connection().exec("ALTER TABLE measurements DROP COLUMN imported_by");
  }
  const auto size = fs::file_size(path);
  try {
    Store s(path);
    FAIL() << "a measurements table without imported_by was accepted";
  } catch (const DbError& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find("table 'measurements' has no column 'imported_by'"), std::string::npos) << w;
    EXPECT_NE(w.find("fresh --data folder"), std::string::npos) << w;
  }
  EXPECT_EQ(fs::file_size(path), size);
  // The stored job is still there for whoever reads the file with the build that wrote it.
  Connection c(path);
  Statement q(c, "SELECT name FROM jobs");
  ASSERT_TRUE(q.step());
  EXPECT_EQ(q.text(0), "kept");
}

TEST_F(StoreTest, IdempotentSubmit) {
  Store s(path);
  auto a = s.submit(R"({"p":1})", "a", "dem", 100, std::string("k1"), "local");
  auto b = s.submit(R"({"p":1})", "a", "dem", 100, std::string("k1"), "local");
  EXPECT_FALSE(a.existing);
  EXPECT_TRUE(b.existing);
  EXPECT_EQ(a.job.id, b.job.id);
  EXPECT_THROW(s.submit(R"({"p":2})", "a", "dem", 100, std::string("k1"), "local"), ConflictError);
  // Without a key every submit is a new job; equal programs share one stored program.
  auto c = s.submit(R"({"p":1})", "a", "dem", 100, std::nullopt, "local");
  EXPECT_NE(c.job.id, a.job.id);
  EXPECT_EQ(c.job.program_id, a.job.program_id);
  EXPECT_EQ(s.program_text(c.job.id), R"({"p":1})");
  EXPECT_EQ(a.job.program_sha256, sha256_hex(R"({"p":1})"));
}

TEST(Sha256, KnownVector) {
  EXPECT_EQ(sha256_hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
}

TEST_F(StoreTest, PagingFiltersAndRecovery) {
  Store s(path);
  for (int k = 0; k < 7; ++k) s.submit("{\"k\":" + std::to_string(k) + "}", "job" + std::to_string(k), "dem", 10, std::nullopt, "t");
  std::vector<std::int64_t> seen;
  JobFilter f;
  f.limit = 3;
  for (;;) {
    auto page = s.jobs(f);
    for (auto& j : page) seen.push_back(j.id);
    if (static_cast<int>(page.size()) < f.limit) break;
    f.after_id = page.back().id;
  }
  EXPECT_EQ(seen, (std::vector<std::int64_t>{1, 2, 3, 4, 5, 6, 7}));
  s.mark_running(2, "/r/2");
  s.mark_running(3, "/r/3");
  s.set_state(3, "interrupted");
  s.set_state(4, "failed", "x");
  JobFilter q;
  q.state = "queued";
  EXPECT_EQ(s.jobs(q).size(), 4u);
  q.state.reset();
  q.name_contains = "job6";
  ASSERT_EQ(s.jobs(q).size(), 1u);
  EXPECT_EQ(s.jobs(q)[0].id, 7);
  // A restart finds the running job and the interrupted one.
  const auto rec = s.recover_interrupted();
  ASSERT_EQ(rec.size(), 2u);
  EXPECT_EQ(rec[0].id, 2);
  EXPECT_EQ(rec[0].attempts, 1);
  EXPECT_EQ(s.job_counts()["interrupted"], 2);
  EXPECT_TRUE(s.job(4)->finished_at.has_value());
  s.add_run(2, "/r/2/results.h5", R"({"steps":10})");
  EXPECT_EQ(s.job(2)->state, "succeeded");
  EXPECT_TRUE(s.run_of_job(2)->complete);
}

TEST_F(StoreTest, RunFileRoundTrip) {
  RunFileContents c;
  c.program_json = R"({"type":"dem"})";
  c.code_version = "test";
  c.summary_json = "{}";
  c.series = {{"time", "s", {0.0, 0.5, 1.0}}, {"energy", "J", {1.0, 2.0, 3.0}}, {"count", "1", {4, 5, 6}}};
  c.snapshot.radius = {0.01, 0.02};
  c.snapshot.positions = {0, 0, 0, 1, 1, 1};
  c.snapshot.velocities = {0, 0, 0, 0, 0, -1};
  c.snapshot.body = {0, 0};
  const std::string h5 = (dir / "r.h5").string();
  write_run_file(h5, c);
  EXPECT_FALSE(fs::exists(h5 + ".tmp"));
  RunFileReader r(h5);
  const auto s = r.series();
  ASSERT_EQ(s.size(), 3u);
  EXPECT_EQ(s[0].name, "time");  // creation order, not alphabetical
  EXPECT_EQ(s[1].name, "energy");
  EXPECT_EQ(s[1].unit, "J");
  EXPECT_EQ(r.read("energy"), (std::vector<double>{1.0, 2.0, 3.0}));
  EXPECT_EQ(r.attribute("program"), c.program_json);
  EXPECT_THROW(r.read("../snapshot/radius"), RunFileError);
  EXPECT_FALSE(r.has_series("nope"));
  c.series[1].values.pop_back();
  EXPECT_THROW(write_run_file(h5, c), RunFileError);
  // Something that is not a run file is refused with a message.
  std::ofstream((dir / "junk.h5").string()) << "not hdf5";
  EXPECT_THROW(RunFileReader((dir / "junk.h5").string()), RunFileError);
}

}  // namespace
}  // namespace bedtwin::db
