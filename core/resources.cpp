#include "core/resources.hpp"

#include <system_error>
#include <vector>

namespace fxr {
namespace {

namespace fs = std::filesystem;

// The installed share folder: <prefix>/bin/fxr -> <prefix>/share/fxr.
fs::path installed_share() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec) return {};
  return exe.parent_path().parent_path() / "share" / "fxr";
}

std::vector<fs::path> roots() { return {installed_share(), fs::path(FXR_SOURCE_DIR)}; }

}  // namespace

fs::path resource_path(const fs::path& p) {
  std::error_code ec;
  if (p.empty() || p.is_absolute() || fs::exists(p, ec)) return p;
  for (const fs::path& root : roots()) {
    if (root.empty()) continue;
    const fs::path candidate = root / p;
    if (fs::exists(candidate, ec)) return candidate;
  }
  return p;
}

std::string resource_search_text() {
  return "relative paths: the current folder, then " + installed_share().string() + ", then " FXR_SOURCE_DIR;
}

}  // namespace fxr
