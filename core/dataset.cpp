#include "core/dataset.hpp"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <functional>
#include <memory>
#include <utility>

#include <hdf5.h>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/hash.hpp"

namespace fxr {
namespace {

namespace fs = std::filesystem;

// RAII for HDF5 ids.
class Id {
 public:
  Id(hid_t id, herr_t (*close)(hid_t), const std::string& what) : id_(id), close_(close) {
    if (id < 0) throw Error(what);
  }
  ~Id() {
    if (id_ >= 0) close_(id_);
  }
  Id(const Id&) = delete;
  Id& operator=(const Id&) = delete;
  operator hid_t() const { return id_; }
  hid_t release() { return std::exchange(id_, -1); }

 private:
  hid_t id_;
  herr_t (*close_)(hid_t);
};

void check(herr_t r, const std::string& what) {
  if (r < 0) throw Error(what);
}

template <typename T>
hid_t h5_type();
template <> hid_t h5_type<float>() { return H5T_NATIVE_FLOAT; }
template <> hid_t h5_type<uint8_t>() { return H5T_NATIVE_UINT8; }
template <> hid_t h5_type<uint32_t>() { return H5T_NATIVE_UINT32; }

template <typename T>
void write_array(hid_t file, const std::string& name, const std::vector<T>& data, std::vector<hsize_t> dims,
                 const std::string& path) {
  const std::string what = path + ": cannot write /" + name;
  Id space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose, what);
  Id dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, what);
  check(H5Pset_obj_track_times(dcpl, false), what);  // no timestamps: same data, same bytes
  Id set(H5Dcreate2(file, name.c_str(), h5_type<T>(), space, H5P_DEFAULT, dcpl, H5P_DEFAULT), H5Dclose, what);
  if (!data.empty()) check(H5Dwrite(set, h5_type<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()), what);
}

template <typename T>
std::vector<T> read_array(hid_t file, const std::string& name, std::vector<hsize_t> want, const std::string& path) {
  const std::string what = path + ": no /" + name + " dataset of the expected shape (not an fxr dataset?)";
  if (H5Lexists(file, name.c_str(), H5P_DEFAULT) <= 0) throw Error(what);
  Id set(H5Dopen2(file, name.c_str(), H5P_DEFAULT), H5Dclose, what);
  Id space(H5Dget_space(set), H5Sclose, what);
  std::vector<hsize_t> dims(want.size());
  if (H5Sget_simple_extent_ndims(space) != static_cast<int>(want.size())) throw Error(what);
  H5Sget_simple_extent_dims(space, dims.data(), nullptr);
  if (dims != want) throw Error(what);
  // The array must be in the file: a header claiming more than the file could
  // hold even compressed is corrupt, not a reason to ask for terabytes.
  const uintmax_t limit = 64 * fs::file_size(path) / sizeof(T) + 1024;
  size_t n = 1;
  for (hsize_t d : dims) {
    if (d != 0 && n > limit / d) throw Error(path + ": /" + name + " claims more data than the file holds (corrupt?)");
    n *= d;
  }
  std::vector<T> out(n);
  if (n) check(H5Dread(set, h5_type<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()), path + ": cannot read /" + name);
  return out;
}

void write_string_attr(hid_t file, const char* name, const std::string& value, const std::string& path) {
  const std::string what = path + ": cannot write attribute " + name;
  Id type(H5Tcopy(H5T_C_S1), H5Tclose, what);
  check(H5Tset_size(type, H5T_VARIABLE), what);
  check(H5Tset_cset(type, H5T_CSET_UTF8), what);
  Id space(H5Screate(H5S_SCALAR), H5Sclose, what);
  Id attr(H5Acreate2(file, name, type, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose, what);
  const char* p = value.c_str();
  check(H5Awrite(attr, type, &p), what);
}

void write_strings_attr(hid_t file, const char* name, const std::vector<std::string>& values, const std::string& path) {
  const std::string what = path + ": cannot write attribute " + name;
  Id type(H5Tcopy(H5T_C_S1), H5Tclose, what);
  check(H5Tset_size(type, H5T_VARIABLE), what);
  check(H5Tset_cset(type, H5T_CSET_UTF8), what);
  const hsize_t n = values.size();
  Id space(H5Screate_simple(1, &n, nullptr), H5Sclose, what);
  Id attr(H5Acreate2(file, name, type, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose, what);
  std::vector<const char*> ptrs;
  for (const auto& v : values) ptrs.push_back(v.c_str());
  check(H5Awrite(attr, type, ptrs.data()), what);
}

template <typename T>
void write_number_attr(hid_t file, const char* name, T value, hid_t type, const std::string& path) {
  const std::string what = path + ": cannot write attribute " + name;
  Id space(H5Screate(H5S_SCALAR), H5Sclose, what);
  Id attr(H5Acreate2(file, name, type, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose, what);
  check(H5Awrite(attr, type, &value), what);
}

std::vector<std::string> read_strings_attr(hid_t file, const char* name, const std::string& path) {
  const std::string what = path + ": no attribute " + name + " (not an fxr dataset?)";
  if (H5Aexists(file, name) <= 0) throw Error(what);
  Id attr(H5Aopen(file, name, H5P_DEFAULT), H5Aclose, what);
  Id space(H5Aget_space(attr), H5Sclose, what);
  const hssize_t n = H5Sget_simple_extent_npoints(space);
  Id type(H5Tcopy(H5T_C_S1), H5Tclose, what);
  check(H5Tset_size(type, H5T_VARIABLE), what);
  check(H5Tset_cset(type, H5T_CSET_UTF8), what);
  std::vector<char*> ptrs(static_cast<size_t>(n), nullptr);
  check(H5Aread(attr, type, ptrs.data()), what);
  std::vector<std::string> out;
  for (char* p : ptrs) out.emplace_back(p ? p : "");
  H5Dvlen_reclaim(type, space, H5P_DEFAULT, ptrs.data());
  return out;
}

std::string read_string_attr(hid_t file, const char* name, const std::string& path) {
  auto v = read_strings_attr(file, name, path);
  return v.empty() ? std::string() : v[0];
}

template <typename T>
T read_number_attr(hid_t obj, const char* name, hid_t type, const std::string& path) {
  const std::string what = path + ": no attribute " + name + " (not an fxr dataset?)";
  if (H5Aexists(obj, name) <= 0) throw Error(what);
  Id attr(H5Aopen(obj, name, H5P_DEFAULT), H5Aclose, what);
  T v{};
  check(H5Aread(attr, type, &v), what);
  return v;
}

// fxr's HDF5 files start with a user block (HDF5 reads past it; h5py and
// h5dump see the file as usual) holding the FNV-1a hash and size of the bytes
// after it: the seal. read_dataset checks it before libhdf5 parses a byte, so a
// truncated or bit-flipped file is one line, not whatever libhdf5 1.10's
// parser does with it (tests/fuzz/known: it can read past its buffers).
constexpr size_t kUserBlock = 512;  // HDF5's smallest
constexpr std::string_view kSealMagic = "fxr-hdf5-seal fnv1a64 ";

using File = std::unique_ptr<FILE, int (*)(FILE*)>;

File open_file(const fs::path& path, const char* mode, const std::string& what) {
  File f(std::fopen(path.c_str(), mode), std::fclose);
  if (!f) throw Error(what + ": " + std::strerror(errno));
  return f;
}

// The hash and count of f's bytes from the end of the user block on.
std::pair<uint64_t, uint64_t> hash_after_block(FILE* f, const std::string& what) {
  if (std::fseek(f, static_cast<long>(kUserBlock), SEEK_SET) != 0) throw Error(what + ": " + std::strerror(errno));
  uint64_t h = fnv1a(""), n = 0;
  std::string buf(1 << 20, '\0');
  while (const size_t got = std::fread(buf.data(), 1, buf.size(), f)) {
    h = fnv1a(std::string_view(buf.data(), got), h);
    n += got;
  }
  if (std::ferror(f)) throw Error(what + ": " + std::strerror(errno));
  return {h, n};
}

std::string seal_text(uint64_t hash, uint64_t size) {
  std::string s = std::string(kSealMagic) + hex(hash) + " bytes " + std::to_string(size) + "\n";
  s.resize(kUserBlock, '\0');
  return s;
}

// Writes the seal into tmp's user block (HDF5 left it zero).
void seal(const fs::path& tmp, const std::string& path) {
  const std::string what = "cannot write " + path;
  File f = open_file(tmp, "r+b", what);
  const auto [hash, size] = hash_after_block(f.get(), what);
  const std::string text = seal_text(hash, size);
  if (std::fseek(f.get(), 0, SEEK_SET) != 0 || std::fwrite(text.data(), 1, text.size(), f.get()) != text.size() ||
      std::fflush(f.get()) != 0) {
    throw Error(what + ": " + std::strerror(errno));
  }
  if (std::fclose(f.release()) != 0) throw Error(what + ": " + std::strerror(errno));
}

// Throws unless the file is unsealed (made before fxr sealed its files, or
// by another program) or its bytes are the ones its seal describes.
void check_seal(const fs::path& file, const std::string& path) {
  File f = open_file(file, "rb", path + ": cannot read");
  std::string head(kUserBlock, '\0');
  head.resize(std::fread(head.data(), 1, head.size(), f.get()));
  if (!head.starts_with(kSealMagic)) return;
  const auto [hash, size] = hash_after_block(f.get(), path + ": cannot read");
  if (head != seal_text(hash, size)) {
    throw Error(path + ": its bytes differ from the checksum in its fxr seal (truncated, corrupt, or edited in "
                "place, e.g. by h5py: `fxr dataset rehash " + path + "` accepts an edit)");
  }
}

// Creates `path` atomically (a temporary sibling, renamed when `body` has
// written everything and the seal is on), without object timestamps: same
// data, same bytes.
void write_h5_atomic(const fs::path& path, const std::function<void(hid_t, const std::string&)>& body) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // errors become one fxr::Error line
  const fs::path tmp = temp_path_for(path);
  const std::string p = path.string();
  errno = 0;  // HDF5's file driver leaves the cause of a failed write here
  try {
    Id fcpl(H5Pcreate(H5P_FILE_CREATE), H5Pclose, p + ": cannot create");
    check(H5Pset_obj_track_times(fcpl, false), p);
    check(H5Pset_userblock(fcpl, kUserBlock), p);
    Id file(H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, fcpl, H5P_DEFAULT), H5Fclose, "cannot write " + p);
    body(file, p);
    check(H5Fflush(file, H5F_SCOPE_GLOBAL), "cannot write " + p);
    check(H5Fclose(file.release()), "cannot write " + p);
    seal(tmp, p);
  } catch (const Error& e) {
    const int err = errno;
    std::error_code ec;
    fs::remove(tmp, ec);
    throw err ? Error(std::string(e.what()) + ": " + std::strerror(err)) : e;
  } catch (...) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw;
  }
  commit_temp(tmp, path);
}

}  // namespace

void Dataset::resize(size_t n, size_t k) {
  count = n;
  targets = k;
  for_each_field([&](const char*, auto& v, const std::vector<size_t>& shape) { v.assign(n * per_sample(shape), 0); });
}

void Dataset::append(const Dataset& o) {
  if (o.targets != targets) throw Error("cannot merge datasets with different blendshape counts");
  if (o.crop_names != crop_names || o.crop_size != crop_size) throw Error("cannot merge datasets with different crops");
  zip_fields(*this, o, [](auto& a, const auto& b, const std::vector<size_t>&) { a.insert(a.end(), b.begin(), b.end()); });
  count += o.count;
}

void write_dataset(const Dataset& d, const fs::path& path) {
  write_h5_atomic(path, [&](hid_t file, const std::string& p) {
    const hsize_t n = d.count;
    d.for_each_field([&](const char* name, const auto& v, const std::vector<size_t>& shape) {
      if (per_sample(shape) == 0) return;  // no crops: no /crops, as before they existed
      std::vector<hsize_t> dims{n};
      dims.insert(dims.end(), shape.begin(), shape.end());
      write_array(file, name, v, dims, p);
    });
    write_array(file, "template", d.template_points, {68, 2}, p);
    write_strings_attr(file, "blendshape_names", d.blendshape_names, p);
    write_string_attr(file, "landmark_source", d.landmark_source, p);
    write_string_attr(file, "face_box_source", d.face_box_source, p);
    write_string_attr(file, "character", d.character, p);
    write_string_attr(file, "config", d.config, p);
    write_string_attr(file, "config_dir", d.config_dir, p);
    write_number_attr<uint64_t>(file, "seed", d.seed, H5T_NATIVE_UINT64, p);
    write_number_attr<int64_t>(file, "format_version", kDatasetFormatVersion, H5T_NATIVE_INT64, p);
    write_number_attr<int64_t>(file, "image_size", d.image_size, H5T_NATIVE_INT64, p);
    write_number_attr<int64_t>(file, "align_size", d.align_size, H5T_NATIVE_INT64, p);
    write_number_attr<uint64_t>(file, "first_sample", d.first_sample, H5T_NATIVE_UINT64, p);
    write_number_attr<uint64_t>(file, "total_count", d.total_count, H5T_NATIVE_UINT64, p);
    std::vector<std::string> keys;
    for (const auto& [key, value] : d.settings) {
      write_number_attr<double>(file, key.c_str(), value, H5T_NATIVE_DOUBLE, p);
      keys.push_back(key);
    }
    write_strings_attr(file, "settings", keys, p);
    if (!d.crop_names.empty()) {
      write_strings_attr(file, "crop_names", d.crop_names, p);
      write_number_attr<int64_t>(file, "crop_size", d.crop_size, H5T_NATIVE_INT64, p);
    }
  });
}

void write_predictions(const fs::path& path, const std::vector<std::string>& names, const std::vector<float>& predicted,
                       const std::vector<float>& truth, const std::vector<uint32_t>& index, const std::string& model,
                       const std::string& data) {
  const hsize_t n = index.size(), k = names.size();
  if (predicted.size() != n * k || truth.size() != n * k) throw Error("write_predictions: sizes do not match");
  write_h5_atomic(path, [&](hid_t file, const std::string& p) {
    write_array(file, "weights", predicted, {n, k}, p);
    write_array(file, "truth", truth, {n, k}, p);
    write_array(file, "index", index, {n}, p);
    write_strings_attr(file, "blendshape_names", names, p);
    write_string_attr(file, "model", model, p);
    write_string_attr(file, "data", data, p);
  });
}

Dataset read_dataset(const fs::path& path, Seal seal_check) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const std::string p = path.string();
  require_file(path);
  if (seal_check == Seal::Check) check_seal(path, p);
  if (H5Fis_hdf5(path.c_str()) <= 0) throw Error(p + ": not an HDF5 file");
  Id file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose, p + ": cannot open (corrupt HDF5?)");
  Dataset d;
  const int64_t version = read_number_attr<int64_t>(file, "format_version", H5T_NATIVE_INT64, p);
  if (version != kDatasetFormatVersion) {
    throw Error(p + ": dataset format version " + std::to_string(version) + ", this fxr reads " +
                std::to_string(kDatasetFormatVersion));
  }
  d.blendshape_names = read_strings_attr(file, "blendshape_names", p);
  d.targets = d.blendshape_names.size();
  {
    const std::string what = p + ": no /weights dataset (not an fxr dataset?)";
    if (H5Lexists(file, "weights", H5P_DEFAULT) <= 0) throw Error(what);
    Id set(H5Dopen2(file, "weights", H5P_DEFAULT), H5Dclose, what);
    Id space(H5Dget_space(set), H5Sclose, what);
    hsize_t dims[2] = {0, 0};
    if (H5Sget_simple_extent_ndims(space) != 2) throw Error(what);
    H5Sget_simple_extent_dims(space, dims, nullptr);
    d.count = dims[0];
  }
  if (H5Aexists(file, "crop_names") > 0) {
    d.crop_names = read_strings_attr(file, "crop_names", p);
    d.crop_size = read_number_attr<int64_t>(file, "crop_size", H5T_NATIVE_INT64, p);
    if (d.crop_names.empty() || d.crop_size < 8 || d.crop_size > 512) throw Error(p + ": bad crop_names / crop_size");
  }
  const hsize_t n = d.count;
  d.for_each_field([&](const char* name, auto& v, const std::vector<size_t>& shape) {
    if (per_sample(shape) == 0) return;
    std::vector<hsize_t> dims{n};
    dims.insert(dims.end(), shape.begin(), shape.end());
    v = read_array<typename std::decay_t<decltype(v)>::value_type>(file, name, dims, p);
  });
  d.template_points = read_array<float>(file, "template", {68, 2}, p);
  d.landmark_source = read_string_attr(file, "landmark_source", p);
  d.face_box_source = read_string_attr(file, "face_box_source", p);
  d.character = read_string_attr(file, "character", p);
  d.config = read_string_attr(file, "config", p);
  d.config_dir = read_string_attr(file, "config_dir", p);
  d.seed = read_number_attr<uint64_t>(file, "seed", H5T_NATIVE_UINT64, p);
  d.image_size = read_number_attr<int64_t>(file, "image_size", H5T_NATIVE_INT64, p);
  d.align_size = read_number_attr<int64_t>(file, "align_size", H5T_NATIVE_INT64, p);
  d.first_sample = read_number_attr<uint64_t>(file, "first_sample", H5T_NATIVE_UINT64, p);
  d.total_count = read_number_attr<uint64_t>(file, "total_count", H5T_NATIVE_UINT64, p);
  for (const auto& key : read_strings_attr(file, "settings", p)) {
    d.settings[key] = read_number_attr<double>(file, key.c_str(), H5T_NATIVE_DOUBLE, p);
  }
  return d;
}

}  // namespace fxr
