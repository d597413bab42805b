#include "view/view.hpp"

#include <nlohmann/json.hpp>
#include <sstream>
#include <vector>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/resources.hpp"

namespace fxr::view {
namespace {

namespace fs = std::filesystem;

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out(1);
  for (char c : line) {
    if (c == ',') out.emplace_back();
    else if (c != '\r') out.back() += c;
  }
  return out;
}

std::string base64(const std::string& bytes) {
  static constexpr char kDigits[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  for (size_t i = 0; i < bytes.size(); i += 3) {
    uint32_t v = static_cast<uint8_t>(bytes[i]) << 16;
    if (i + 1 < bytes.size()) v |= static_cast<uint8_t>(bytes[i + 1]) << 8;
    if (i + 2 < bytes.size()) v |= static_cast<uint8_t>(bytes[i + 2]);
    out += kDigits[(v >> 18) & 63];
    out += kDigits[(v >> 12) & 63];
    out += i + 1 < bytes.size() ? kDigits[(v >> 6) & 63] : '=';
    out += i + 2 < bytes.size() ? kDigits[v & 63] : '=';
  }
  return out;
}

double number(const std::string& v, const std::string& where) {
  try {
    size_t used = 0;
    const double x = std::stod(v, &used);
    if (used == v.size()) return x;
  } catch (const std::exception&) {
  }
  throw Error(where + ": '" + v + "' is not a number");
}

// The CSV's frames as the page's data (weights of a frame without a face: 0).
nlohmann::json page_data(const ViewInput& in) {
  std::istringstream s(in.csv);
  std::string line;
  std::getline(s, line);
  const std::vector<std::string> head = split(line);
  const size_t n = head.size();
  if (n < 7 || head[0] != "frame" || head[1] != "time_s" || head[n - 4] != "yaw" || head[n - 1] != "face_found") {
    throw Error(in.csv_name + ": not a CSV of a sequence from fxr retarget (frame,time_s,<shapes>,yaw,pitch,roll," +
                "face_found; --arkit and photo CSVs are not shown)");
  }
  nlohmann::json names = nlohmann::json::array(), frames = nlohmann::json::array(), times = nlohmann::json::array(),
                 found = nlohmann::json::array(), weights = nlohmann::json::array();
  for (size_t k = 2; k + 4 < n; ++k) names.push_back(head[k]);
  for (size_t row = 2; std::getline(s, line); ++row) {
    if (line.empty()) continue;
    const std::vector<std::string> v = split(line);
    const std::string where = in.csv_name + " line " + std::to_string(row);
    if (v.size() != n) throw Error(where + ": " + std::to_string(v.size()) + " fields, the header has " + std::to_string(n));
    frames.push_back(number(v[0], where));
    times.push_back(number(v[1], where));
    const bool face = v[n - 1] == "1";
    found.push_back(face);
    nlohmann::json w = nlohmann::json::array();
    for (size_t k = 2; k + 4 < n; ++k) w.push_back(face ? number(v[k], where) : 0.0);
    weights.push_back(std::move(w));
  }
  if (frames.empty()) throw Error(in.csv_name + ": no frames");
  return {{"title", in.title},   {"video", in.video.empty() ? "" : in.video.filename().string()},
          {"names", names},      {"frames", frames},
          {"times", times},      {"found", found},
          {"weights", weights},  {"glb", base64(in.glb)}};
}

}  // namespace

void write_view(const fs::path& out, const ViewInput& in) {
  const fs::path bundle = resource_path("data/viewer/viewer.js"), page = resource_path("view/page/index.html");
  if (!fs::is_regular_file(bundle)) {
    throw Error(bundle.string() + ": no viewer bundle (three.js; run scripts/fetch_viewer.sh, which npm installs it)");
  }
  const std::string data = "window.FXR_VIEW = " + page_data(in).dump() + ";\n";
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) throw Error(out.string() + ": cannot make the folder (" + ec.message() + ")");
  write_file_atomic(out / "viewer.js", read_file(bundle));
  write_file_atomic(out / "data.js", data);
  if (!in.video.empty()) {  // copied, not read into memory: a video may be large
    require_file(in.video, "video file");
    const fs::path tmp = temp_path_for(out / in.video.filename());
    fs::copy_file(in.video, tmp, fs::copy_options::overwrite_existing, ec);
    if (ec) {
      const std::string why = ec.message();
      fs::remove(tmp, ec);
      throw Error("cannot write " + (out / in.video.filename()).string() + ": " + why);
    }
    commit_temp(tmp, out / in.video.filename());
  }
  write_file_atomic(out / "index.html", read_file(page));
}

}  // namespace fxr::view
