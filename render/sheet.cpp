#include "render/sheet.hpp"

#include <cstdio>
#include <string>

namespace fxr::render {

Image render_sheet(FaceRenderer& r, const SheetOptions& o) {
  struct Tile {
    Weights weights;
    Pose pose;
    std::string caption;
  };
  std::vector<Tile> tiles;
  const Character& c = r.character();
  for (size_t k = 0; k < c.targets.size(); ++k) tiles.push_back({{{k, 1.0f}}, {}, c.targets[k].name});
  const Pose poses[] = {{0, 0, 0}, {-30, 0, 0}, {30, 0, 0}, {-60, 0, 0}, {0, 20, 0}, {0, -20, 0}, {0, 0, 20}};
  for (const Pose& p : poses) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "pose %+.0f,%+.0f,%+.0f", p.yaw_deg, p.pitch_deg, p.roll_deg);
    tiles.push_back({{}, p, buf});
  }
  std::vector<Image> images;
  std::vector<std::string> captions;
  for (size_t i = 0; i < tiles.size(); ++i) {
    Frame f = r.render(tiles[i].weights, tiles[i].pose, o.seed + i);
    if (o.draw_landmarks) draw_points(f.image, f.landmarks.points, f.landmarks.visible, 1);
    images.push_back(std::move(f.image));
    captions.push_back(tiles[i].caption);
  }
  return contact_sheet(images, captions, o.columns,
                       "fxr: " + std::to_string(c.targets.size()) + " blendshapes at weight 1, then head poses (yaw,pitch,roll)  |  identity " + c.identity);
}

}  // namespace fxr::render
