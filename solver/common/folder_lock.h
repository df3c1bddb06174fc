#pragma once
// An exclusive lock on an output folder (flock on DIR/.lock): two processes never write one run,
// bed or report. The lock goes with the process, so a killed one leaves nothing to clean up.
#include <chrono>
#include <stdexcept>
#include <string>

namespace bedtwin {

class FolderBusy : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class FolderLock {
 public:
  // Creates `dir` if missing and takes its lock, waiting up to `wait` for a holder to let go;
  // throws FolderBusy naming the folder when it is still held, std::runtime_error when the lock
  // file cannot be made.
  explicit FolderLock(const std::string& dir, std::chrono::milliseconds wait = std::chrono::milliseconds(0));
  // The lock of a folder that is replaced whole while held (a saved bed written beside and swapped
  // in): its lock file lies beside it, PARENT/.NAME.lock, and the folder is not created.
  static FolderLock beside(const std::string& dir);
  ~FolderLock();
  FolderLock(FolderLock&& o) noexcept;
  FolderLock(const FolderLock&) = delete;
  FolderLock& operator=(const FolderLock&) = delete;

 private:
  FolderLock(const std::string& file, const std::string& dir, std::chrono::milliseconds wait);
  int fd_ = -1;
};

}  // namespace bedtwin
