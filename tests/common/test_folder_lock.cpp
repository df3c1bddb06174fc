// The output-folder lock (solver/common/folder_lock.h): one holder at a time, the second told who
// holds what, the lock free again when the holder goes, and a wait that outlasts a short holder.
#include <gtest/gtest.h>
#include <unistd.h>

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

}  // namespace
}  // namespace bedtwin
