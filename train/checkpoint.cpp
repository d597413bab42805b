#include "train/checkpoint.hpp"

#include <torch/serialize/input-archive.h>

#include <sstream>

#include "core/error.hpp"

namespace fxr::train {

void load_archive_bytes(torch::serialize::InputArchive& a, const std::string& bytes, const std::filesystem::path& file) {
  std::istringstream s(bytes);
  try {
    a.load_from(s);
  } catch (const std::exception&) {  // c10::Error, and the std ones torch's unpickler lets out
    throw Error(file.string() + ": not a torch checkpoint (corrupt?)");
  }
}

}  // namespace fxr::train
