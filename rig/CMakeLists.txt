# rig: the rig facts fxr needs on a character it did not make (landmark
# vertices, jaw substitutes, eyeballs), found by the detector on renders.
add_library(fxr_rig landmarks.cpp)
target_link_libraries(fxr_rig PUBLIC fxr_core fxr_render fxr_face PRIVATE fxr_warnings nlohmann_json::nlohmann_json)
