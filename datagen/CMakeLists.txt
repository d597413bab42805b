# datagen: pose and expression samplers, the Reasonable Array, the generator.
add_library(fxr_datagen config.cpp dataset_stats.cpp generator.cpp pose_bank.cpp reasonable.cpp samplers.cpp)
target_link_libraries(fxr_datagen PUBLIC fxr_core fxr_render fxr_face PRIVATE fxr_warnings spdlog::spdlog)
