# face: face detection and 68 landmarks (dlib), sRT alignment, image crops, head pose (PnP).
add_library(fxr_face align.cpp crops.cpp detector.cpp head_pose.cpp)
target_link_libraries(fxr_face PUBLIC fxr_core fxr_render PRIVATE fxr_warnings dlib::dlib opencv_calib3d)
