#include "core/atomic_file.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>

#include "core/error.hpp"

namespace fxr {

std::filesystem::path temp_path_for(const std::filesystem::path& path) {
  namespace fs = std::filesystem;
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  if (!fs::is_directory(dir)) {
    throw Error("cannot write " + path.string() + ": directory " + dir.string() + " does not exist");
  }
  std::string name = ".";
  name += path.filename().string();
  name += ".tmp-";
  name += std::to_string(::getpid());
  return dir / name;
}

void commit_temp(const std::filesystem::path& tmp, const std::filesystem::path& path) {
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    throw Error("cannot write " + path.string() + ": " + ec.message());
  }
}

void write_file_atomic(const std::filesystem::path& path, std::string_view bytes) {
  const std::filesystem::path tmp = temp_path_for(path);
  {
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) {
      throw Error("cannot write " + path.string() + ": " + std::strerror(errno));
    }
    // The first failure's errno is the cause (ENOSPC on a full disk).
    int err = 0;
    if (std::fwrite(bytes.data(), 1, bytes.size(), f) != bytes.size()) err = errno;
    if (!err && std::fflush(f) != 0) err = errno;
    if (!err && ::fsync(::fileno(f)) != 0) err = errno;
    if (std::fclose(f) != 0 && !err) err = errno;
    if (err) {
      std::error_code ec;
      std::filesystem::remove(tmp, ec);
      throw Error("cannot write " + path.string() + ": " + std::strerror(err));
    }
  }
  commit_temp(tmp, path);
}

void check_writable(const std::filesystem::path& path) {
  namespace fs = std::filesystem;
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  if (!fs::is_directory(dir)) {
    throw Error("cannot write " + path.string() + ": directory " + dir.string() + " does not exist");
  }
  if (::access(dir.c_str(), W_OK) != 0) {
    throw Error("cannot write " + path.string() + ": directory " + dir.string() + " is not writable");
  }
  if (fs::is_directory(path)) throw Error("cannot write " + path.string() + ": it is a directory");
}

FileLock::FileLock(const std::filesystem::path& file, const std::string& who) {
  fd_ = ::open(file.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw Error("cannot lock " + file.string() + ": " + std::strerror(errno));
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    ::close(fd_);
    if (err == EWOULDBLOCK) throw Error(file.parent_path().string() + ": in use by another " + who);
    throw Error("cannot lock " + file.string() + ": " + std::strerror(err));
  }
}

FileLock::~FileLock() { ::close(fd_); }

void require_file(const std::filesystem::path& path, const std::string& what) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw Error(path.string() + ": a folder, not a " + what);
  if (!std::filesystem::is_regular_file(path, ec)) throw Error(path.string() + ": no such " + what);
}

std::string read_file(const std::filesystem::path& path) {
  require_file(path);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot open for reading");
  // One read of the whole file (the landmark model is 100 MB; a stream
  // copied through a growing buffer costs a copy per doubling).
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) throw Error(path.string() + ": cannot read its size (" + ec.message() + ")");
  std::string bytes(static_cast<size_t>(size), '\0');
  if (!in.read(bytes.data(), static_cast<std::streamsize>(bytes.size()))) throw Error(path.string() + ": cannot read it");
  return bytes;
}

}  // namespace fxr
