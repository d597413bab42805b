# core: errors, config reading, the character model and its file formats.
add_library(fxr_core
  appearance.cpp atomic_file.cpp character.cpp dataset.cpp gltf_import.cpp gltf_io.cpp gltf_read.cpp ict_import.cpp
  image.cpp
  parallel.cpp progress.cpp resources.cpp video.cpp yaml_util.cpp)
target_include_directories(fxr_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fxr_core
  PUBLIC Eigen3::Eigen yaml-cpp
  PRIVATE fxr_warnings TinyGLTF::TinyGLTF LibArchive::LibArchive nlohmann_json::nlohmann_json
          opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio ${HDF5_C_LIBRARIES})
target_include_directories(fxr_core SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
find_package(Threads REQUIRED)
target_link_libraries(fxr_core PUBLIC Threads::Threads)
# The build's own source tree: resource_path's last place to look (configs/, scripts/).
set_source_files_properties(resources.cpp PROPERTIES COMPILE_DEFINITIONS FXR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
