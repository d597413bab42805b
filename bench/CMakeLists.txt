# bench: figures printed by scripts/bench.sh (never asserted by tests).
add_executable(fxr_bench render_bench.cpp)
target_link_libraries(fxr_bench PRIVATE fxr_core fxr_render fxr_datagen fxr_warnings)
add_executable(fxr_infer_bench infer_bench.cpp)
target_link_libraries(fxr_infer_bench PRIVATE fxr_core fxr_train fxr_warnings opencv_core)
add_executable(fxr_eyes_bench eyes_bench.cpp)
target_link_libraries(fxr_eyes_bench PRIVATE fxr_core fxr_render fxr_face fxr_retarget fxr_warnings)
add_executable(fxr_sum_bench sum_bench.cpp)
target_link_libraries(fxr_sum_bench PRIVATE fxr_core fxr_train fxr_warnings)
