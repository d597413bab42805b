#pragma once
// Outputs are written to a temporary sibling and renamed into place, so an
// interrupted run never leaves a file that looks complete.
#include <filesystem>
#include <string>
#include <string_view>

namespace fxr {

// Writes `bytes` to `path` atomically. Throws fxr::Error naming the path when the
// directory is missing or unwritable.
void write_file_atomic(const std::filesystem::path& path, std::string_view bytes);

// A hidden temporary sibling of `path` (same directory, so rename is atomic),
// after checking the directory exists. For writers that need a file name
// (HDF5); finish with commit_temp.
std::filesystem::path temp_path_for(const std::filesystem::path& path);
// Renames tmp onto path (removing tmp and throwing on failure).
void commit_temp(const std::filesystem::path& tmp, const std::filesystem::path& path);

// Fails early (before long work) when `path` could not be written later.
void check_writable(const std::filesystem::path& path);

// An exclusive lock on `file` (made if missing) while the object lives, so two
// processes cannot write one output at once. flock: the kernel drops it when
// the process ends, however it ends, so a killed run leaves no stale lock.
// Throws fxr::Error "<file's folder>: in use by another <who>" when one
// holds it (the lock lives in the folder it guards).
class FileLock {
 public:
  FileLock(const std::filesystem::path& file, const std::string& who);
  ~FileLock();
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;

 private:
  int fd_ = -1;
};

// Throws fxr::Error "<path>: no such <what>" when nothing is there, or
// "<path>: a folder, not a <what>" when a folder is: the mistake named.
void require_file(const std::filesystem::path& path, const std::string& what = "file");

// Reads a whole file; throws fxr::Error naming the path if it cannot.
std::string read_file(const std::filesystem::path& path);

}  // namespace fxr
