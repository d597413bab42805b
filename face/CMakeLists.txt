# face: face detection and 68 landmarks (dlib), sRT alignment, image crops, head pose (PnP).
# fxr_embed_detector is a build step, not a module: it decodes dlib's
# compressed face detector once, at build time, into a source file
# (face/embed_detector.cpp says why).
add_executable(fxr_embed_detector embed_detector.cpp)
target_link_libraries(fxr_embed_detector PRIVATE fxr_warnings dlib::dlib)
add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/frontal_face_detector.cpp
                   COMMAND fxr_embed_detector ${CMAKE_CURRENT_BINARY_DIR}/frontal_face_detector.cpp
                   DEPENDS fxr_embed_detector
                   COMMENT "dlib's face detector, decoded once")
add_library(fxr_face align.cpp crops.cpp detector.cpp head_pose.cpp ${CMAKE_CURRENT_BINARY_DIR}/frontal_face_detector.cpp)
target_link_libraries(fxr_face PUBLIC fxr_core fxr_render PRIVATE fxr_warnings dlib::dlib opencv_calib3d)
