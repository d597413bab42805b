#pragma once
// Reading glTF 2.0 data with bounds checks: the file (binary or text), index
// and float accessors (dense or sparse). Shared by fxr's own character file
// and the import of anyone's glTF/VRM head; every failure is an fxr::Error
// naming the file.
#include <tiny_gltf.h>

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "core/character.hpp"

namespace fxr::gltf {

[[noreturn]] void fail(const std::string& file, const std::string& what);

// The whole model (.glb, .gltf with its buffers, .vrm: a .glb). Images are
// not decoded: with `image_bytes`, each image's encoded bytes (one entry per
// model image, empty where its file could not be read).
tinygltf::Model read_gltf_model(const std::filesystem::path& path, std::vector<std::string>* image_bytes = nullptr);

// "image/png" or "image/jpeg" by the bytes' signature, else "".
std::string image_mime(const std::string& bytes);
// A PNG's size from its header (0 x 0 when it has none).
std::pair<uint32_t, uint32_t> png_size(const std::string& bytes);

// Unsigned integer indices from a buffer view; every one must be below `limit`.
std::vector<uint32_t> read_indices(const tinygltf::Model& m, int view, size_t offset, int component_type,
                                   size_t count, const std::string& file, size_t limit);
// A float VEC3 accessor, dense or sparse (bufferView absent = zeros).
std::vector<Vec3> read_vec3(const tinygltf::Model& m, int accessor_index, const std::string& file);
// Any accessor as floats, `components` per element (float, or integers:
// normalised to [0,1] when the accessor says so, else as their values: joint
// ids), sparse substitutions applied. Throws when its type has another count.
std::vector<float> read_floats(const tinygltf::Model& m, int accessor_index, int components, const std::string& file);

}  // namespace fxr::gltf
