# train: landmarks-to-weights networks (libtorch), trainer, metrics, ablation.
# Torch is private and only network.cpp, trainer.cpp, run_dir.cpp and distributed.cpp include
# it (~30 s each).
add_library(fxr_train ablation.cpp conventions.cpp distributed.cpp inputs.cpp metrics.cpp network.cpp onnx_export.cpp regions.cpp run_dir.cpp train_config.cpp trainer.cpp)
target_link_libraries(fxr_train PUBLIC fxr_core fxr_face fxr_render fxr_datagen
                      PRIVATE fxr_warnings ${TORCH_LIBRARIES} onnx onnx_proto protobuf::libprotobuf opencv_dnn spdlog::spdlog nlohmann_json::nlohmann_json yaml-cpp)
target_compile_definitions(fxr_train PRIVATE FXR_VERSION="${PROJECT_VERSION}")
# Lets the fused Adam loop vectorise sqrt (nothing here reads errno).
target_compile_options(fxr_train PRIVATE -fno-math-errno)
# c10d's Gloo header is empty unless told Debian's libtorch has Gloo (it does);
# the Gloo headers themselves are libgloo-dev's.
set_source_files_properties(distributed.cpp PROPERTIES COMPILE_DEFINITIONS USE_C10D_GLOO)
