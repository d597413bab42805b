#include "core/gltf_read.hpp"

#include <cstring>

#include "core/atomic_file.hpp"
#include "core/error.hpp"

namespace fxr::gltf {
namespace {
// More than any face mesh has, and small enough that byte counts cannot overflow.
constexpr size_t kMaxCount = size_t{1} << 24;

const unsigned char* view_data(const tinygltf::Model& m, int view_index, size_t offset, size_t bytes,
                               const std::string& file) {
  if (view_index < 0 || static_cast<size_t>(view_index) >= m.bufferViews.size()) {
    fail(file, "accessor refers to a missing buffer view");
  }
  const auto& view = m.bufferViews[static_cast<size_t>(view_index)];
  if (view.buffer < 0 || static_cast<size_t>(view.buffer) >= m.buffers.size()) {
    fail(file, "buffer view refers to a missing buffer");
  }
  const auto& buf = m.buffers[static_cast<size_t>(view.buffer)].data;
  // Each term is checked against the buffer first, so the sums cannot wrap.
  if (view.byteOffset > buf.size() || offset > buf.size() || bytes > buf.size() ||
      view.byteOffset + offset + bytes > buf.size() || offset + bytes > view.byteLength) {
    fail(file, "buffer view out of range (truncated file?)");
  }
  return buf.data() + view.byteOffset + offset;
}

const tinygltf::Accessor& accessor(const tinygltf::Model& m, int index, const std::string& file) {
  if (index < 0 || static_cast<size_t>(index) >= m.accessors.size()) fail(file, "missing accessor");
  const auto& acc = m.accessors[static_cast<size_t>(index)];
  if (acc.count > kMaxCount) fail(file, "accessor of more than 2^24 elements (corrupt?)");
  return acc;
}

// One component at p as a float.
float component(const unsigned char* p, int type, bool normalized) {
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_FLOAT: {
      float x;
      std::memcpy(&x, p, 4);
      return x;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return normalized ? p[0] / 255.0f : p[0];
    case TINYGLTF_COMPONENT_TYPE_BYTE: {
      const auto x = static_cast<int8_t>(p[0]);
      return normalized ? std::max(x / 127.0f, -1.0f) : x;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
      uint16_t x;
      std::memcpy(&x, p, 2);
      return normalized ? x / 65535.0f : x;
    }
    case TINYGLTF_COMPONENT_TYPE_SHORT: {
      int16_t x;
      std::memcpy(&x, p, 2);
      return normalized ? std::max(x / 32767.0f, -1.0f) : x;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
      uint32_t x;
      std::memcpy(&x, p, 4);
      return static_cast<float>(x);
    }
    default: return 0;
  }
}
// tinygltf's image callback: keeps each image's encoded bytes (from the GLB's
// buffer, a data URI or a file next to a .gltf) and decodes nothing; fxr
// decodes the textures it draws itself.
bool keep_image_bytes(tinygltf::Image*, const int index, std::string*, std::string*, int, int,
                      const unsigned char* bytes, int size, void* user) {
  auto* out = static_cast<std::vector<std::string>*>(user);
  if (index < 0 || size < 0) return false;
  if (out->size() <= static_cast<size_t>(index)) out->resize(static_cast<size_t>(index) + 1);
  (*out)[static_cast<size_t>(index)].assign(reinterpret_cast<const char*>(bytes), static_cast<size_t>(size));
  return true;
}
}  // namespace

void fail(const std::string& file, const std::string& what) { throw Error(file + ": " + what); }

std::string image_mime(const std::string& bytes) {
  if (bytes.size() >= 8 && bytes.compare(0, 8, "\x89PNG\r\n\x1a\n") == 0) return "image/png";
  if (bytes.size() >= 3 && static_cast<unsigned char>(bytes[0]) == 0xFF && static_cast<unsigned char>(bytes[1]) == 0xD8 &&
      static_cast<unsigned char>(bytes[2]) == 0xFF) {
    return "image/jpeg";
  }
  return "";
}

std::pair<uint32_t, uint32_t> png_size(const std::string& bytes) {
  // The signature, then the IHDR chunk: length, "IHDR", width, height (big-endian).
  if (image_mime(bytes) != "image/png" || bytes.size() < 24 || bytes.compare(12, 4, "IHDR") != 0) return {0, 0};
  auto be32 = [&](size_t at) {
    uint32_t x = 0;
    for (size_t i = 0; i < 4; ++i) x = (x << 8) | static_cast<unsigned char>(bytes[at + i]);
    return x;
  };
  return {be32(16), be32(20)};
}

tinygltf::Model read_gltf_model(const std::filesystem::path& path, std::vector<std::string>* image_bytes) {
  const std::string file = path.string();
  const std::string bytes = read_file(path);
  tinygltf::Model m;
  tinygltf::TinyGLTF loader;
  std::vector<std::string> images;
  loader.SetImageLoader(&keep_image_bytes, &images);
  std::string err, warn;
  const bool ok = bytes.size() >= 4 && bytes.compare(0, 4, "glTF") == 0
                      ? loader.LoadBinaryFromMemory(&m, &err, &warn,
                                                    reinterpret_cast<const unsigned char*>(bytes.data()),
                                                    static_cast<unsigned>(bytes.size()))
                      : loader.LoadASCIIFromString(&m, &err, &warn, bytes.data(),
                                                   static_cast<unsigned>(bytes.size()),
                                                   path.parent_path().string());
  if (!ok) {
    std::string msg = err.empty() ? "not a glTF file" : err;
    while (!msg.empty() && (msg.back() == '\n' || msg.back() == ' ')) msg.pop_back();
    for (auto& ch : msg) if (ch == '\n') ch = ';';
    fail(file, "not a valid glTF file (" + msg + ")");
  }
  images.resize(m.images.size());  // an image whose file is missing stays empty
  if (image_bytes) *image_bytes = std::move(images);
  return m;
}

std::vector<uint32_t> read_indices(const tinygltf::Model& m, int view, size_t offset, int component_type,
                                   size_t count, const std::string& file, size_t limit) {
  const int size = tinygltf::GetComponentSizeInBytes(static_cast<uint32_t>(component_type));
  if (size <= 0) fail(file, "index accessor of unsupported component type");
  if (count > kMaxCount) fail(file, "index accessor of more than 2^24 entries (corrupt?)");
  const unsigned char* p = view_data(m, view, offset, count * static_cast<size_t>(size), file);
  std::vector<uint32_t> out(count);
  for (size_t i = 0; i < count; ++i) {
    switch (component_type) {
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: out[i] = p[i]; break;
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
        uint16_t x;
        std::memcpy(&x, p + 2 * i, 2);
        out[i] = x;
        break;
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: std::memcpy(&out[i], p + 4 * i, 4); break;
      default: fail(file, "index accessor of unsupported component type");
    }
    if (out[i] >= limit) fail(file, "index out of range");
  }
  return out;
}

std::vector<Vec3> read_vec3(const tinygltf::Model& m, int accessor_index, const std::string& file) {
  const auto& acc = accessor(m, accessor_index, file);
  if (acc.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT || acc.type != TINYGLTF_TYPE_VEC3) {
    fail(file, "expected a float VEC3 accessor (quantised positions: decode them first, e.g. gltf-transform dequantize)");
  }
  const std::vector<float> f = read_floats(m, accessor_index, 3, file);
  std::vector<Vec3> out(acc.count);
  for (size_t i = 0; i < acc.count; ++i) out[i] = Vec3(f[3 * i], f[3 * i + 1], f[3 * i + 2]);
  return out;
}

std::vector<float> read_floats(const tinygltf::Model& m, int accessor_index, int components, const std::string& file) {
  const auto& acc = accessor(m, accessor_index, file);
  if (tinygltf::GetNumComponentsInType(static_cast<uint32_t>(acc.type)) != components) {
    fail(file, "accessor of " + std::to_string(tinygltf::GetNumComponentsInType(static_cast<uint32_t>(acc.type))) +
                   " components where " + std::to_string(components) + " are expected");
  }
  const int size = tinygltf::GetComponentSizeInBytes(static_cast<uint32_t>(acc.componentType));
  if (size <= 0) fail(file, "accessor of unsupported component type");
  const size_t element = static_cast<size_t>(size) * static_cast<size_t>(components);
  std::vector<float> out(acc.count * static_cast<size_t>(components), 0.0f);
  auto read_run = [&](const unsigned char* p, size_t stride, size_t count, const uint32_t* ids) {
    for (size_t i = 0; i < count; ++i) {
      const size_t at = (ids ? ids[i] : i) * static_cast<size_t>(components);
      for (int k = 0; k < components; ++k) {
        out[at + static_cast<size_t>(k)] = component(p + i * stride + static_cast<size_t>(k * size), acc.componentType, acc.normalized);
      }
    }
  };
  if (acc.bufferView >= 0) {
    if (static_cast<size_t>(acc.bufferView) >= m.bufferViews.size()) fail(file, "accessor refers to a missing buffer view");
    const auto& view = m.bufferViews[static_cast<size_t>(acc.bufferView)];
    if (view.byteStride > 1024) fail(file, "buffer view stride out of range");
    const size_t stride = view.byteStride ? view.byteStride : element;
    const unsigned char* p = view_data(m, acc.bufferView, acc.byteOffset, acc.count ? (acc.count - 1) * stride + element : 0, file);
    read_run(p, stride, acc.count, nullptr);
  }
  if (acc.sparse.isSparse) {
    const std::vector<uint32_t> ids =
        read_indices(m, acc.sparse.indices.bufferView, static_cast<size_t>(acc.sparse.indices.byteOffset),
                     acc.sparse.indices.componentType, static_cast<size_t>(acc.sparse.count), file, acc.count);
    const unsigned char* vals = view_data(m, acc.sparse.values.bufferView,
                                          static_cast<size_t>(acc.sparse.values.byteOffset), ids.size() * element, file);
    read_run(vals, element, ids.size(), ids.data());
  }
  return out;
}

}  // namespace fxr::gltf
