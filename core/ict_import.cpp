#include "core/ict_import.hpp"

#include <archive.h>
#include <archive_entry.h>

#include <charconv>
#include <cmath>
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/random.hpp"

namespace fxr {
namespace {

namespace fs = std::filesystem;

// ICT's own part table (README, "Face Model Topology" and "Eyeball Details").
struct PartSpec {
  const char* name;
  uint32_t first, last;
};
constexpr PartSpec kIctParts[] = {
    {"face", 0, 9408},
    {"head_neck", 9409, 11247},
    {"mouth_socket", 11248, 13293},
    {"eye_socket_left", 13294, 13677},
    {"eye_socket_right", 13678, 14061},
    {"gums_tongue", 14062, 17038},
    {"teeth", 17039, 21450},
    {"sclera_left", 21451, 22220},
    {"iris_left", 22221, 23020},
    {"sclera_right", 23021, 23790},
    {"iris_right", 23791, 24590},
    {"lacrimal_fluid_left", 24591, 24794},
    {"lacrimal_fluid_right", 24795, 24998},
    {"eye_blend_left", 24999, 25022},
    {"eye_blend_right", 25023, 25046},
    {"eye_occlusion_left", 25047, 25198},
    {"eye_occlusion_right", 25199, 25350},
    {"eyelashes_left", 25351, 26034},
    {"eyelashes_right", 26035, 26718},
};
constexpr uint32_t kIctVertexCount = 26719;
constexpr float kCentimetre = 0.01f;  // ICT is in cm, glTF in metres
constexpr la_int64_t kMaxEntryBytes = la_int64_t{1} << 30;

// The files we need, by base name, from either a directory or the archive.
class IctSource {
 public:
  explicit IctSource(const fs::path& source) : source_(source) {
    if (!fs::exists(source)) throw Error(source.string() + ": no such file or directory");
    is_archive_ = !fs::is_directory(source);
    if (!is_archive_) {
      if (fs::is_regular_file(source / "FaceXModel" / "generic_neutral_mesh.obj")) {
        model_dir_ = source / "FaceXModel";
        readme_ = source / "README.md";
      } else if (fs::is_regular_file(source / "generic_neutral_mesh.obj")) {
        model_dir_ = source;
        readme_ = source.parent_path() / "README.md";
      } else {
        throw Error(source.string() +
                    ": not an ICT-FaceKit directory (no FaceXModel/generic_neutral_mesh.obj)");
      }
    }
  }

  // Every file whose base name `wanted` accepts, in one pass over the source
  // (one decompression of the archive). Name -> contents.
  std::map<std::string, std::string> read(const std::function<bool(const std::string&)>& wanted) const {
    std::map<std::string, std::string> files;
    if (!is_archive_) {
      for (const auto& entry : fs::directory_iterator(model_dir_)) {
        const std::string name = entry.path().filename().string();
        if (name != "README.md" && wanted(name)) files[name] = read_file(entry.path());
      }
      if (wanted("README.md") && fs::is_regular_file(readme_)) files["README.md"] = read_file(readme_);
      return files;
    }
    std::unique_ptr<archive, decltype(&archive_read_free)> a(archive_read_new(), &archive_read_free);
    archive_read_support_filter_all(a.get());
    archive_read_support_format_all(a.get());
    if (archive_read_open_filename(a.get(), source_.c_str(), 1 << 20) != ARCHIVE_OK) {
      throw Error(source_.string() + ": not a readable archive (" + archive_error_string(a.get()) + ")");
    }
    archive_entry* entry = nullptr;
    for (;;) {
      const int r = archive_read_next_header(a.get(), &entry);
      if (r == ARCHIVE_EOF) break;
      if (r != ARCHIVE_OK) throw Error(source_.string() + ": not a readable archive (" + archive_error_string(a.get()) + ")");
      const fs::path path = archive_entry_pathname(entry);
      const std::string name = path.filename().string();
      // The model files live in FaceXModel/, the README beside it.
      const bool in_model = path.parent_path().filename() == "FaceXModel";
      if (!wanted(name) || (name == "README.md") == in_model) continue;
      // The header's size, bounded: ICT's largest file is a few MB.
      const la_int64_t size = archive_entry_size(entry);
      if (!archive_entry_size_is_set(entry) || size < 0 || size > kMaxEntryBytes) {
        throw Error(source_.string() + ": corrupt entry " + path.string() + " (no size, or over 1 GiB)");
      }
      std::string text(static_cast<size_t>(size), '\0');
      const la_ssize_t got = archive_read_data(a.get(), text.data(), text.size());
      if (got < 0 || static_cast<size_t>(got) != text.size()) {
        throw Error(source_.string() + ": corrupt entry " + path.string() + " (" +
                    (got < 0 ? archive_error_string(a.get()) : "truncated") + ")");
      }
      files[name] = std::move(text);
    }
    return files;
  }

  // The contents of `name`, or an error saying the source lacks it.
  static std::string& need(std::map<std::string, std::string>& files, const std::string& name,
                           const fs::path& source) {
    const auto it = files.find(name);
    if (it == files.end()) {
      throw Error(source.string() + ": lacks " + name + " (is this ICT-FaceKit?)");
    }
    return it->second;
  }

 private:
  fs::path source_, model_dir_, readme_;
  bool is_archive_ = false;
};

struct Obj {
  std::vector<Vec3> vertices;       // metres
  std::vector<Triangle> triangles;  // fan-triangulated polygons
};

[[noreturn]] void obj_error(const std::string& file, size_t line, const char* what) {
  throw Error(file + ":" + std::to_string(line) + ": " + what);
}

float parse_float(const char*& p, const char* end, const std::string& file, size_t line) {
  while (p < end && (*p == ' ' || *p == '\t')) ++p;
  float v = 0;
  const auto [q, ec] = std::from_chars(p, end, v);
  if (ec != std::errc() || !std::isfinite(v)) obj_error(file, line, "malformed vertex line");
  p = q;
  return v;
}

Obj parse_obj(const std::string& text, const std::string& file, bool with_faces) {
  Obj obj;
  const char* p = text.data();
  const char* end = p + text.size();
  size_t line = 0;
  while (p < end) {
    const char* eol = static_cast<const char*>(memchr(p, '\n', static_cast<size_t>(end - p)));
    if (!eol) eol = end;
    ++line;
    if (eol - p > 2 && p[0] == 'v' && p[1] == ' ') {
      const char* q = p + 2;
      Vec3 v;
      for (int i = 0; i < 3; ++i) v[i] = parse_float(q, eol, file, line) * kCentimetre;
      obj.vertices.push_back(v);
    } else if (with_faces && eol - p > 2 && p[0] == 'f' && p[1] == ' ') {
      std::vector<uint32_t> poly;
      const char* q = p + 2;
      while (q < eol) {
        while (q < eol && (*q == ' ' || *q == '\t' || *q == '\r')) ++q;
        if (q >= eol) break;
        uint32_t idx = 0;
        const auto [r, ec] = std::from_chars(q, eol, idx);
        if (ec != std::errc() || idx == 0) obj_error(file, line, "malformed face line");
        poly.push_back(idx - 1);
        q = r;
        while (q < eol && *q != ' ' && *q != '\t') ++q;  // skip /vt/vn
      }
      if (poly.size() < 3) obj_error(file, line, "face with fewer than 3 vertices");
      for (size_t i = 1; i + 1 < poly.size(); ++i) {
        obj.triangles.push_back({poly[0], poly[i], poly[i + 1]});
      }
    }
    p = eol + 1;
  }
  if (obj.vertices.empty()) throw Error(file + ": no vertices (not an OBJ mesh?)");
  for (const auto& t : obj.triangles) {
    for (const uint32_t v : t) {
      if (v >= obj.vertices.size()) throw Error(file + ": a face refers to vertex " + std::to_string(v + 1) + " of " + std::to_string(obj.vertices.size()));
    }
  }
  return obj;
}

// The README lists the jawline substitutes as a line of ids after a heading.
template <size_t N>
std::array<uint32_t, N> readme_ids(const std::string& readme, const std::string& heading) {
  const size_t at = readme.find(heading);
  if (at == std::string::npos) throw Error("ICT README.md: no '" + heading + "' list");
  size_t p = readme.find_first_of("0123456789", at + heading.size());
  std::array<uint32_t, N> ids{};
  for (size_t i = 0; i < N; ++i) {
    if (p == std::string::npos) throw Error("ICT README.md: short list '" + heading + "'");
    const auto [q, ec] = std::from_chars(readme.data() + p, readme.data() + readme.size(), ids[i]);
    if (ec != std::errc()) throw Error("ICT README.md: bad list '" + heading + "'");
    p = static_cast<size_t>(q - readme.data());
    const size_t next = readme.find_first_not_of(", ", p);
    p = (next != std::string::npos && std::isdigit(static_cast<unsigned char>(readme[next])))
            ? next
            : std::string::npos;
  }
  return ids;
}

std::string mode_file(int i) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "identity%03d.obj", i);
  return buf;
}

}  // namespace

std::string arkit_name(const std::string& n) {
  if (n.ends_with("_L")) return n.substr(0, n.size() - 2) + "Left";
  if (n.ends_with("_R")) return n.substr(0, n.size() - 2) + "Right";
  return n;
}

IdentitySpec parse_identity(const std::string& text, double sigma) {
  IdentitySpec s;
  s.sigma = sigma;
  if (text == "neutral") return s;
  if (text.starts_with("random:")) {
    const std::string v = text.substr(7);
    const auto [p, ec] = std::from_chars(v.data(), v.data() + v.size(), s.seed);
    if (ec != std::errc() || p != v.data() + v.size() || v.empty()) {
      throw Error("--identity: '" + text + "': seed is not a non-negative integer");
    }
    s.kind = IdentitySpec::Kind::Random;
    return s;
  }
  int mode = 0;
  const auto [p, ec] = std::from_chars(text.data(), text.data() + text.size(), mode);
  if (ec == std::errc() && p == text.data() + text.size()) {
    if (mode < 0 || mode >= kIctIdentityModes) {
      throw Error("--identity: mode " + text + " is outside 0-" +
                  std::to_string(kIctIdentityModes - 1));
    }
    s.kind = IdentitySpec::Kind::Mode;
    s.mode = mode;
    return s;
  }
  if (text.ends_with(".json")) {
    s.kind = IdentitySpec::Kind::File;
    s.file = text;
    return s;
  }
  throw Error("--identity: '" + text + "' is not neutral, a mode number, random:SEED or a .json file");
}

std::vector<double> identity_coefficients(const IdentitySpec& spec) {
  std::vector<double> c;
  switch (spec.kind) {
    case IdentitySpec::Kind::Neutral:
      break;
    case IdentitySpec::Kind::Mode:
      c.assign(kIctIdentityModes, 0.0);
      c[static_cast<size_t>(spec.mode)] = 1.0;
      break;
    case IdentitySpec::Kind::Random: {
      Rng rng(spec.seed, 0x1D);
      for (int i = 0; i < kIctIdentityModes; ++i) c.push_back(rng.normal(0.0, spec.sigma));
      break;
    }
    case IdentitySpec::Kind::File: {
      nlohmann::json j;
      try {
        j = nlohmann::json::parse(read_file(spec.file));
        c = j.at("identity_coefficients").get<std::vector<double>>();
      } catch (const nlohmann::json::exception& e) {
        throw Error(spec.file.string() + ": not an ICT coefficient file (" + e.what() + ")");
      }
      // ICT's sample files carry 200 entries for the full model; light has 100.
      if (c.size() < kIctIdentityModes) {
        throw Error(spec.file.string() + ": needs " + std::to_string(kIctIdentityModes) +
                    " identity_coefficients, has " + std::to_string(c.size()));
      }
      c.resize(kIctIdentityModes);
      break;
    }
  }
  return c;
}

Character import_ict(const fs::path& source, const IdentitySpec& identity, bool with_modes) {
  const IctSource src(source);
  const std::vector<double> coeffs = identity_coefficients(identity);

  // One pass: the index, the README and every non-identity mesh (we learn the
  // expression list only from the index), plus the identity modes in use.
  std::set<std::string> modes;
  for (int i = 0; i < kIctIdentityModes; ++i) {
    const bool used = static_cast<size_t>(i) < coeffs.size() && coeffs[size_t(i)] != 0.0;
    if (used || with_modes) modes.insert(mode_file(i));  // only the modes needed
  }
  auto files = src.read([&](const std::string& name) {
    if (name.starts_with("identity")) return modes.contains(name);
    return name.ends_with(".obj") || name == "vertex_indices.json" || name == "README.md";
  });
  const std::string readme = IctSource::need(files, "README.md", source);
  std::vector<std::string> expressions;
  std::vector<uint32_t> landmark_ids;
  try {
    const auto j = nlohmann::json::parse(IctSource::need(files, "vertex_indices.json", source));
    expressions = j.at("expressions").get<std::vector<std::string>>();
    landmark_ids = j.at("idx_to_landmark_verts").get<std::vector<uint32_t>>();
  } catch (const nlohmann::json::exception& e) {
    throw Error("ICT vertex_indices.json: " + std::string(e.what()));
  }
  if (landmark_ids.size() != kNumLandmarks) {
    throw Error("ICT vertex_indices.json: expected 68 landmark vertices, got " +
                std::to_string(landmark_ids.size()));
  }

  Obj neutral = parse_obj(IctSource::need(files, "generic_neutral_mesh.obj", source),
                          "generic_neutral_mesh.obj", true);
  std::map<std::string, std::vector<Vec3>> meshes;  // name -> vertices
  std::vector<std::string> wanted(modes.begin(), modes.end());
  for (const auto& e : expressions) wanted.push_back(e + ".obj");
  for (const auto& name : wanted) meshes[name] = parse_obj(IctSource::need(files, name, source), name, false).vertices;
  files.clear();
  const size_t n = neutral.vertices.size();
  if (n != kIctVertexCount) {
    throw Error("generic_neutral_mesh.obj: " + std::to_string(n) + " vertices, ICT has " +
                std::to_string(kIctVertexCount));
  }
  for (const auto& [name, v] : meshes) {
    if (v.size() != n) {
      throw Error(name + ": " + std::to_string(v.size()) + " vertices, the neutral has " +
                  std::to_string(n));
    }
  }

  Character c;
  c.triangles = std::move(neutral.triangles);
  for (const auto& p : kIctParts) c.parts.push_back({p.name, p.first, p.last - p.first + 1});
  // Group triangles by part (ICT already orders faces so; the stable sort makes it
  // a guarantee) so the glTF's per-part primitives reload in the same order.
  std::stable_sort(c.triangles.begin(), c.triangles.end(),
                   [&](const Triangle& a, const Triangle& b) {
                     return &c.part_of(a[0]) < &c.part_of(b[0]);  // parts vector is in vertex order
                   });
  // Identity: neutral + sum_i c_i (identity_i - neutral), in double then rounded once.
  c.neutral = neutral.vertices;
  if (!coeffs.empty()) {
    std::vector<Eigen::Vector3d> acc(n);
    for (size_t v = 0; v < n; ++v) acc[v] = neutral.vertices[v].cast<double>();
    for (int i = 0; i < kIctIdentityModes; ++i) {
      const double ci = coeffs[static_cast<size_t>(i)];
      if (ci == 0.0) continue;
      const auto& mode = meshes.at(mode_file(i));
      for (size_t v = 0; v < n; ++v) {
        acc[v] += ci * (mode[v].cast<double>() - neutral.vertices[v].cast<double>());
      }
    }
    for (size_t v = 0; v < n; ++v) c.neutral[v] = acc[v].cast<float>();
  }
  c.identity_coefficients = coeffs;
  switch (identity.kind) {
    case IdentitySpec::Kind::Neutral: c.identity = "neutral"; break;
    case IdentitySpec::Kind::Mode: c.identity = "mode:" + std::to_string(identity.mode); break;
    case IdentitySpec::Kind::Random:
      c.identity = "random:" + std::to_string(identity.seed) + " sigma=" + std::to_string(identity.sigma);
      break;
    case IdentitySpec::Kind::File: c.identity = "file:" + identity.file.filename().string(); break;
  }

  // Expression deltas, computed on the generic mesh and kept sparse: exactly the
  // vertices whose coordinates differ.
  for (const auto& e : expressions) {
    const auto& verts = meshes.at(e + ".obj");
    SparseTarget t;
    t.name = arkit_name(e);
    for (uint32_t v = 0; v < n; ++v) {
      const Vec3 d = verts[v] - neutral.vertices[v];
      if (d != Vec3::Zero()) {
        t.indices.push_back(v);
        t.deltas.push_back(d);
      }
    }
    c.targets.push_back(std::move(t));
  }

  std::copy(landmark_ids.begin(), landmark_ids.end(), c.landmarks.begin());
  c.jaw_right_substitutes = readme_ids<8>(readme, "Right jawline (substitutes 0-7");
  c.jaw_left_substitutes = readme_ids<8>(readme, "Left jawline (substitutes 9-16");

  c.eyes = fit_eyes(c, c.neutral);
  c.head_centre = head_centre_of(c.eyes);
  if (with_modes) {
    for (int i = 0; i < kIctIdentityModes; ++i) {
      const auto& mode = meshes.at(mode_file(i));
      std::vector<Vec3> d(n);
      for (size_t v = 0; v < n; ++v) d[v] = mode[v] - neutral.vertices[v];
      c.identity_modes.push_back(std::move(d));
    }
  }
  c.validate();
  return c;
}

}  // namespace fxr
