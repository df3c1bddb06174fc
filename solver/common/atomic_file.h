#pragma once
#include <string>

namespace bedtwin {
// Writes `data` to `path` through a temporary file in the same folder, fsync and rename, so a
// reader sees either the old file or the complete new one.
void write_file_atomic(const std::string& path, const std::string& data);
// Flushes a finished file to disk and renames it into place (for files written by a library,
// such as HDF5, under a temporary name).
void sync_and_rename(const std::string& tmp, const std::string& path);
// Reads a whole file; throws std::runtime_error naming the path.
std::string read_file(const std::string& path);
}  // namespace bedtwin
