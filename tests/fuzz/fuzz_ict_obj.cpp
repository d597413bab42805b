// The OBJ meshes of an ICT-FaceKit folder: the input is the neutral mesh and
// the one expression mesh the folder's index lists.
#include "core/ict_import.hpp"
#include "core/landmarks.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  namespace fz = fxr::fuzz;
  const auto dir = fz::scratch() / "ICT-FaceKit";
  static const bool made = [&] {
    std::string ids;
    for (size_t i = 0; i < fxr::kNumLandmarks; ++i) {
      if (i) ids += ',';
      ids += std::to_string(i);
    }
    fz::write(dir / "FaceXModel" / "vertex_indices.json",
              R"({"expressions": ["jawOpen"], "idx_to_landmark_verts": [)" + ids + "]}");
    fz::write(dir / "README.md", "Jawline substitutes: 1, 2, 3\n");
    return true;
  }();
  (void)made;
  fz::write(dir / "FaceXModel" / "generic_neutral_mesh.obj", fz::text(data, size));
  fz::write(dir / "FaceXModel" / "jawOpen.obj", fz::text(data, size));
  fz::load([&] { fxr::import_ict(dir, fxr::parse_identity("neutral"), false); });
  return 0;
}
