# retarget: the video pipeline, blink and gaze modules, outputs, preview,
# evaluation. No torch here: the network runs behind train::Model.
add_library(fxr_retarget calibration.cpp evaluate.cpp eyes.cpp outputs.cpp pipeline.cpp preview.cpp passes.cpp refine.cpp
            vmc.cpp)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBLO REQUIRED IMPORTED_TARGET liblo)  # OSC for the VMC protocol (retarget/vmc)
target_link_libraries(fxr_retarget PUBLIC fxr_core fxr_face fxr_render fxr_train
                      PRIVATE fxr_warnings fxr_datagen nlohmann_json::nlohmann_json PkgConfig::LIBLO)
