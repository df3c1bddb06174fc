// The output-folder lock (solver/common/folder_lock.h): one holder at a time, the second told who
// holds what, the lock free again when the holder goes, and a wait that outlasts a short holder.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <optional>
#include <string>
#include <thread>

#include "solver/common/folder_lock.h"

namespace bedtwin {
namespace {

namespace fs = std::filesystem;

TEST(FolderLock, OneHolderAtATime) {
  const fs::path dir = fs::temp_directory_path() / ("bedtwin-lock-" + std::to_string(::getpid())) / "out";
  fs::remove_all(dir.parent_path());
  std::optional<FolderLock> first;
  first.emplace(dir.string());  // makes the folder
  EXPECT_TRUE(fs::exists(dir / ".lock"));
  try {
    FolderLock second(dir.string());
    ADD_FAILURE() << "a second lock on a held folder";
  } catch (const FolderBusy& e) {
    EXPECT_NE(std::string(e.what()).find("another bedtwin process is writing to '" + dir.string() + "'"), std::string::npos) << e.what();
  }
  // A holder that lets go within the wait: the waiting lock gets the folder.
  std::thread release([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    first.reset();
  });
  EXPECT_NO_THROW(FolderLock waited(dir.string(), std::chrono::seconds(5)));
  release.join();
  EXPECT_NO_THROW(FolderLock again(dir.string()));
  fs::remove_all(dir.parent_path());
}

// The lock of a folder swapped whole (a saved bed): beside it, the folder not made, a trailing
// separator naming the same lock; a wait that runs out ends in FolderBusy.
TEST(FolderLock, BesideAFolderThatIsSwapped) {
  const fs::path root = fs::temp_directory_path() / ("bedtwin-lock-beside-" + std::to_string(::getpid()));
  fs::remove_all(root);
  fs::create_directories(root);
  const fs::path bed = root / "bed";
  {
    FolderLock held = FolderLock::beside(bed.string());
    EXPECT_FALSE(fs::exists(bed));
    EXPECT_TRUE(fs::exists(root / ".bed.lock"));
    EXPECT_THROW(FolderLock::beside(bed.string() + "/"), FolderBusy);
    const auto t0 = std::chrono::steady_clock::now();
    fs::create_directories(bed);
    EXPECT_NO_THROW(FolderLock inside(bed.string()));  // another file: the folder's own lock
    std::optional<FolderLock> first;
    first.emplace(bed.string());
    EXPECT_THROW(FolderLock(bed.string(), std::chrono::milliseconds(300)), FolderBusy);
    EXPECT_GE(std::chrono::steady_clock::now() - t0, std::chrono::milliseconds(300));
  }
  EXPECT_NO_THROW(FolderLock::beside(bed.string()));
  fs::remove_all(root);
}

}  // namespace
}  // namespace bedtwin
