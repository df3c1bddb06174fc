#include "solver/dem/resume_journal.h"

#include <filesystem>
#include <stdexcept>

#include "bedtwin/build_id.h"
#include "solver/common/atomic_file.h"

namespace bedtwin::dem {

namespace fs = std::filesystem;
using nlohmann::json;

ResumeJournal::ResumeJournal(std::string dir, std::string format, json identity, std::string what)
    : dir_(std::move(dir)), format_(std::move(format)), what_(std::move(what)), identity_(std::move(identity)) {}

std::string ResumeJournal::file() const { return (fs::path(dir_) / "resume.json").string(); }

json ResumeJournal::load() const {
  if (!active() || !fs::exists(file())) return nullptr;
  json st;
  try {
    st = json::parse(read_file(file()));
  } catch (const json::exception& e) {
    throw std::runtime_error("resume state '" + file() + "' unreadable (" + e.what() + ")");
  }
  if (!st.is_object() || st.value("format", "") != format_ || !st.contains("identity") || !st.contains("checkpoint"))
    throw std::runtime_error("'" + file() + "' is not a resume state of this kind (" + format_ + ")");
  if (st["identity"] != identity_)
    throw std::runtime_error("'" + dir_ + "' holds a stopped run of other " + what_ + "; remove it (or start fresh) to run these");
  generation_ = st.value("generation", 0);
  const json& b = st.contains("builds") ? st["builds"] : json();
  builds_.clear();
  if (b.is_array())
    for (const json& e : b)
      if (e.is_string()) builds_.push_back(e.get<std::string>());
  if (builds_.empty()) builds_.push_back("unrecorded");
  return st;
}

std::string ResumeJournal::checkpoint(const json& st) const {
  return (fs::path(dir_) / st.at("checkpoint").get<std::string>()).string();
}

void ResumeJournal::save(json st, const DemSystem& sys) {
  if (!active()) return;
  fs::create_directories(dir_);
  const std::string old = "resume-" + std::to_string(generation_) + ".ckpt";
  ++generation_;
  const std::string name = "resume-" + std::to_string(generation_) + ".ckpt";
  sys.write_checkpoint((fs::path(dir_) / name).string());
  st["format"] = format_;
  st["identity"] = identity_;
  st["generation"] = generation_;
  st["checkpoint"] = name;
  builds_ = builds_of_run();
  st["builds"] = builds_;
  write_file_atomic(file(), st.dump() + "\n");
  fs::remove(fs::path(dir_) / old);
}

const char* build_id() { return kBuildId; }

std::vector<std::string> ResumeJournal::builds_of_run() const {
  std::vector<std::string> b = builds_;
  if (b.empty() || b.back() != kBuildId) b.push_back(kBuildId);
  return b;
}

void ResumeJournal::clear() const {
  if (active()) clear_resume_points(dir_);
}

void clear_resume_points(const std::string& dir) {
  std::error_code ec;
  fs::remove(fs::path(dir) / "resume.json", ec);
  // Every generation: a kill between a new checkpoint and its resume.json leaves one unnamed.
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    if (n.rfind("resume-", 0) == 0 && n.size() > 12 && n.compare(n.size() - 5, 5, ".ckpt") == 0) fs::remove(e.path(), ec);
  }
}

ResumePoint read_resume_point(const std::string& dir) {
  const auto f = fs::path(dir) / "resume.json";
  if (dir.empty() || !fs::exists(f)) return {};
  try {
    const json st = json::parse(read_file(f.string()));
    const json& stage = st.at("stage");
    return {stage.is_string() ? stage.get<std::string>() : stage.dump(), st.value("detail", std::string()), st.value("simulated_s", 0.0)};
  } catch (const json::exception& e) {
    throw std::runtime_error("resume state '" + f.string() + "' unreadable (" + e.what() + ")");
  }
}

}  // namespace bedtwin::dem
