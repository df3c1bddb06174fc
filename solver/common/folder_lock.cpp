#include "solver/common/folder_lock.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <thread>

namespace bedtwin {

namespace {
// DIR without a trailing separator ("beds/b/" is "beds/b").
std::filesystem::path folder(const std::string& dir) {
  std::filesystem::path p = std::filesystem::path(dir).lexically_normal();
  if (p.filename().empty()) p = p.parent_path();
  return p;
}
}  // namespace

FolderLock::FolderLock(const std::string& dir, std::chrono::milliseconds wait)
    : FolderLock((std::filesystem::create_directories(folder(dir)), folder(dir) / ".lock").string(), dir, wait) {}

FolderLock FolderLock::beside(const std::string& dir) {
  const std::filesystem::path p = folder(dir);
  std::string name = ".";
  name += p.filename().string();
  name += ".lock";
  return FolderLock((p.parent_path() / name).string(), dir, std::chrono::milliseconds(0));
}

FolderLock::FolderLock(const std::string& file, const std::string& dir, std::chrono::milliseconds wait) {
  fd_ = ::open(file.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw std::runtime_error("cannot create the lock file '" + file + "': " + std::strerror(errno));
  const auto until = std::chrono::steady_clock::now() + wait;
  for (;;) {
    if (::flock(fd_, LOCK_EX | LOCK_NB) == 0) return;
    const int err = errno;
    if (err != EWOULDBLOCK) {  // no locks on this file system, or another failure: not "busy"
      ::close(fd_);
      fd_ = -1;
      throw std::runtime_error("cannot lock '" + file + "': " + std::strerror(err));
    }
    if (std::chrono::steady_clock::now() >= until) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ::close(fd_);
  fd_ = -1;
  throw FolderBusy("another bedtwin process is writing to '" + dir + "' (it holds " + file +
                   "): wait for it to finish or stop, or give another output folder");
}

FolderLock::FolderLock(FolderLock&& o) noexcept : fd_(o.fd_) { o.fd_ = -1; }

FolderLock::~FolderLock() {
  if (fd_ >= 0) ::close(fd_);
}

}  // namespace bedtwin
