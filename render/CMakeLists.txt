# render: camera, materials, the Embree ray tracer, the face renderer and the
# headless-Blender backend (its Python script is embedded at configure time).
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/blender_render.py FXR_BLENDER_SCRIPT)
# file(READ) is not tracked: an edited script must re-run the configure step.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS blender_render.py)
configure_file(blender_script.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/render/blender_script.hpp @ONLY)
add_library(fxr_render blender_backend.cpp camera.cpp camera_look.cpp face_renderer.cpp ray_tracer.cpp render_config.cpp sheet.cpp)
target_include_directories(fxr_render PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(fxr_render PUBLIC fxr_core PRIVATE fxr_warnings embree nlohmann_json::nlohmann_json)
