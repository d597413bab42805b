# train: landmarks-to-weights networks (libtorch), trainer, metrics, ablation.
# Torch is private and only network.cpp, trainer.cpp, run_dir.cpp, distributed.cpp and module_trainer.cpp include
# all of it (~30 s each); checkpoint.cpp its serialization.
set(torch_sources distributed.cpp module_trainer.cpp network.cpp run_dir.cpp trainer.cpp)
set(other_sources ablation.cpp checkpoint.cpp conventions.cpp image_module.cpp inputs.cpp metrics.cpp onnx_export.cpp regions.cpp
    run_meta.cpp train_config.cpp variant.cpp)
if(FXR_FUZZ)
  # clang cannot compile libtorch 1.13's headers as C++20 (libstdc++ 12's
  # constexpr vector of an incomplete IValue): the fuzz build has the loaders,
  # and checkpoint.cpp, torch's parser, as the C++17 it is written in.
  add_library(fxr_train ${other_sources})
  set_source_files_properties(checkpoint.cpp PROPERTIES COMPILE_OPTIONS -std=c++17)
else()
  add_library(fxr_train ${torch_sources} ${other_sources})
endif()
target_link_libraries(fxr_train PUBLIC fxr_core fxr_face fxr_render fxr_datagen
                      PRIVATE fxr_warnings ${TORCH_LIBRARIES} onnx onnx_proto protobuf::libprotobuf opencv_dnn spdlog::spdlog nlohmann_json::nlohmann_json yaml-cpp)
target_compile_definitions(fxr_train PRIVATE FXR_VERSION="${PROJECT_VERSION}")
# Lets the fused Adam loop vectorise sqrt (nothing here reads errno).
target_compile_options(fxr_train PRIVATE -fno-math-errno)
# c10d's Gloo header is empty unless told Debian's libtorch has Gloo (it does);
# the Gloo headers themselves are libgloo-dev's.
set_source_files_properties(distributed.cpp PROPERTIES COMPILE_DEFINITIONS USE_C10D_GLOO)
