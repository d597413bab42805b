#pragma once
// Where a user's checkpoint file meets libtorch's parser (internal to
// train/). C++17 and torch's serialization header only, so that the fuzz
// build (clang, which cannot compile libtorch 1.13's headers as C++20)
// compiles it as it is.
#include <filesystem>
#include <string>

namespace torch::serialize {
class InputArchive;
}

namespace fxr::train {

// Loads `bytes`, read from `file`, into `a`; throws fxr::Error naming the file
// when they are not a torch archive.
void load_archive_bytes(torch::serialize::InputArchive& a, const std::string& bytes, const std::filesystem::path& file);

}  // namespace fxr::train
