#pragma once
// Where fxr finds the files it ships (configs/, scripts/), so a default such as
// configs/reasonable.yaml works from any folder and after `cmake --install`.
#include <filesystem>
#include <string>

namespace fxr {

// Where `fxr character import` writes, and every command that takes
// --character looks, unless told otherwise (relative to the current folder).
inline constexpr const char* kDefaultCharacter = "data/characters/ict.glb";

// `p` itself when it exists (or is absolute); otherwise, for a relative path,
// the first of <prefix>/share/fxr/p beside the running binary (installed),
// then the source tree the binary was built from. Returns `p` unchanged when
// none exists, so the caller's "no such file" names what was asked for.
std::filesystem::path resource_path(const std::filesystem::path& p);

// One line for --help: the places resource_path looks, in order.
std::string resource_search_text();

}  // namespace fxr
