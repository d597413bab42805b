#pragma once
// The character model every stage shares: a fixed-topology triangle mesh with
// linear blendshape targets, the 68 landmark vertex ids and the rig facts the
// renderer needs (parts, eyeballs, head centre). Units are metres, +Y up, the
// face looks along +Z, the subject's left is +X (glTF conventions).
#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "core/landmarks.hpp"

namespace fxr {

using Vec3 = Eigen::Vector3f;
using Triangle = std::array<uint32_t, 3>;

// The eye blendshapes (ARKit's names), by side, the subject's Left then Right,
// and look direction, In, Out, Up, Down.
inline constexpr std::array<std::array<const char*, 4>, 2> kEyeLookNames{
    {{"eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft", "eyeLookDownLeft"},
     {"eyeLookInRight", "eyeLookOutRight", "eyeLookUpRight", "eyeLookDownRight"}}};
inline constexpr std::array<const char*, 2> kEyeBlinkNames{"eyeBlinkLeft", "eyeBlinkRight"};
inline constexpr std::array<const char*, 2> kEyeSquintNames{"eyeSquintLeft", "eyeSquintRight"};
inline constexpr std::array<const char*, 2> kEyeWideNames{"eyeWideLeft", "eyeWideRight"};

// A contiguous run of vertices that forms one part of the head (ICT's parts).
struct VertexRange {
  std::string name;  // e.g. "face", "iris_left", "eye_occlusion_right"
  uint32_t first = 0;
  uint32_t count = 0;
  // The part's own glTF textures (an imported head's), by index into
  // Character::textures; -1: none, fxr paints the part itself.
  int base_color_texture = -1;
  int normal_texture = -1;
  bool contains(uint32_t v) const { return v >= first && v < first + count; }
};

// Only the vertices a target moves, so deformation touches nothing else.
struct SparseTarget {
  std::string name;               // ARKit style, e.g. "eyeBlinkLeft"
  std::vector<uint32_t> indices;  // ascending vertex ids
  std::vector<Vec3> deltas;       // same length as indices
};

// An image a character carries as its file gave it: PNG or JPEG bytes,
// sampled through Character::uvs (glTF's: u right, v down from the top row).
// Base colours are sRGB, normal maps tangent-space (glTF's +Y up in the map).
struct Texture {
  std::string mime;   // "image/png" or "image/jpeg"
  std::string bytes;  // encoded, unchanged
};

struct Eyeball {
  Vec3 centre = Vec3::Zero();
  float radius = 0.0f;
};

struct Character {
  std::vector<Vec3> neutral;
  std::vector<Triangle> triangles;
  std::vector<VertexRange> parts;
  std::vector<SparseTarget> targets;
  // TEXCOORD_0 per vertex, or empty (no part textured).
  std::vector<Eigen::Vector2f> uvs;
  std::vector<Texture> textures;
  std::array<uint32_t, kNumLandmarks> landmarks{};
  // Stand-ins for jaw contour points 0-7 (subject's right) and 9-16 (left) when
  // the original vertex is hidden on a turned head (ICT README).
  std::array<uint32_t, 8> jaw_right_substitutes{};
  std::array<uint32_t, 8> jaw_left_substitutes{};
  std::array<Eyeball, 2> eyes;  // [0] subject's left (+X), [1] right
  Vec3 head_centre = Vec3::Zero();  // pivot of the head pose
  std::string identity = "neutral";  // how the face was made, for provenance
  std::vector<double> identity_coefficients;  // c_i used (empty: generic face)
  // Optional identity model (ICT's PCA modes): dense deltas from the generic face,
  // so another person is neutral + sum_i (c'_i - c_i) * mode_i.
  std::vector<std::vector<Vec3>> identity_modes;

  size_t vertex_count() const { return neutral.size(); }
  // Index of a target by name, or nullopt.
  std::optional<size_t> find_target(std::string_view name) const;
  // Part holding vertex v (throws if none).
  const VertexRange& part_of(uint32_t v) const;
  const VertexRange* find_part(std::string_view name) const;
  // Throws fxr::Error when sizes or indices are inconsistent.
  void validate() const;
};

// Blendshape weights by target index; absent targets are 0.
using Weights = std::vector<std::pair<size_t, float>>;

// The character's target index of each of a model's (or dataset's: `whose`)
// blendshape names, in order. Throws fxr::Error naming the first name the
// character lacks.
std::vector<size_t> target_indices(const Character& c, const std::vector<std::string>& names,
                                   const std::string& whose = "model");

// fxr's blendshape names: ARKit's 52 and ICT's split browInnerUp and
// cheekPuff (Left/Right), the names an imported character's targets are
// matched to, and that configs may name for characters that lack them.
const std::vector<std::string>& known_target_names();
bool is_known_target_name(const std::string& name);
// ARKit has one browInnerUp and one cheekPuff where ICT has a Left and a
// Right of each: a side's name -> the single shape's ("cheekPuffRight" ->
// "cheekPuff"); "" for any other name (the single shapes included).
std::string single_of_side(const std::string& name);

// How a model's weights (in `names` order) drive a character that may not be
// the one it was trained on, by name: per character target, the model
// weights that move it and their factors. A target of the same name takes
// the weight; ARKit's single browInnerUp / cheekPuff takes the mean of a
// model's Left and Right, and a character's Left and Right both take a
// model's single one. The model's names nothing takes are in `dropped`.
struct DriveMap {
  std::vector<std::vector<std::pair<size_t, float>>> from;  // per character target
  std::vector<std::string> dropped;
};
DriveMap drive_map(const Character& c, const std::vector<std::string>& names);
// The character's weights for a model's (names.size() floats); 0s left out.
Weights drive(const DriveMap& m, const float* weights);

// Where `name` is in `names` (a model's blendshapes), or nullopt.
std::optional<size_t> index_of(const std::vector<std::string>& names, const std::string& name);

// A dense vector of n weights as Weights: entry k drives target k, or
// target[k] when given a map from target_indices. Entries <= 0 are left out
// (they move nothing).
Weights sparse_weights(const float* w, size_t n, const std::vector<size_t>& target = {});

// Parses "jawOpen=0.8,mouthSmileLeft=0.5" against the character's targets.
// Unknown names and weights outside [0,1] are errors naming the entry.
Weights parse_weights(const Character& c, std::string_view text);

// positions = neutral + sum_k w_k * delta_k, touching only the listed targets.
void deform(const Character& c, const Weights& w, std::vector<Vec3>& positions);
// The same on another neutral mesh (an identity) of the same topology.
void deform(const Character& c, std::span<const Vec3> neutral, const Weights& w, std::vector<Vec3>& positions);

// The neutral mesh of another identity with coefficients `c` (absolute, like
// identity_coefficients). Requires identity_modes.
std::vector<Vec3> identity_face(const Character& c, std::span<const double> coefficients);

// Eyeball spheres and head pivot of a neutral mesh (as the importer computes them).
std::array<Eyeball, 2> fit_eyes(const Character& c, std::span<const Vec3> neutral);
Vec3 head_centre_of(const std::array<Eyeball, 2>& eyes);

// Least-squares sphere through points (used to find the eyeball centres).
Eyeball fit_sphere(std::span<const Vec3> points);

// Unit vertex normals (area-weighted face normals) of a mesh.
std::vector<Vec3> vertex_normals(std::span<const Vec3> positions,
                                 std::span<const Triangle> triangles);

}  // namespace fxr
