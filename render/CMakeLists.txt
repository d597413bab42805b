# render: camera, materials, the Embree ray tracer and the face renderer.
add_library(fxr_render camera.cpp face_renderer.cpp ray_tracer.cpp render_config.cpp sheet.cpp)
target_link_libraries(fxr_render PUBLIC fxr_core PRIVATE fxr_warnings embree)
