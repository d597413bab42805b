# cli: the single `fxr` binary.
add_executable(fxr main.cpp character_commands.cpp data_commands.cpp flags.cpp render_commands.cpp retarget_commands.cpp
                   train_commands.cpp)
target_link_libraries(fxr PRIVATE fxr_core fxr_render fxr_face fxr_datagen fxr_train fxr_retarget fxr_rig fxr_view fxr_warnings CLI11::CLI11 spdlog::spdlog
                      nlohmann_json::nlohmann_json)
install(TARGETS fxr RUNTIME DESTINATION bin)
