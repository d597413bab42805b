# rig: the rig facts fxr needs on a character it did not make (landmark
# vertices, jaw substitutes, eyeballs, found by the detector on renders;
# identity modes from smooth geometric deformations; a painted skin for a
# character without textures).
add_library(fxr_rig identity.cpp landmarks.cpp skin.cpp)
target_link_libraries(fxr_rig PUBLIC fxr_core fxr_render fxr_face PRIVATE fxr_warnings nlohmann_json::nlohmann_json)
