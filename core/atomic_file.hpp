#pragma once
// Outputs are written to a temporary sibling and renamed into place, so an
// interrupted run never leaves a file that looks complete.
#include <filesystem>
#include <string_view>

namespace fxr {

// Writes `bytes` to `path` atomically. Throws fxr::Error naming the path when the
// directory is missing or unwritable.
void write_file_atomic(const std::filesystem::path& path, std::string_view bytes);

// Fails early (before long work) when `path` could not be written later.
void check_writable(const std::filesystem::path& path);

// Reads a whole file; throws fxr::Error naming the path if it cannot.
std::string read_file(const std::filesystem::path& path);

}  // namespace fxr
