# view: `fxr view`'s page, the video beside the animated character in three.js
# (view/page; its bundle data/viewer/viewer.js comes from scripts/fetch_viewer.sh).
add_library(fxr_view view.cpp)
target_link_libraries(fxr_view PUBLIC fxr_core PRIVATE fxr_warnings nlohmann_json::nlohmann_json)
