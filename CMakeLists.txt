cmake_minimum_required(VERSION 3.25)
project(fxr VERSION 0.1.0 LANGUAGES C CXX)  # C: FindHDF5 probes with the C compiler

# Build-time matters on a 2-core machine: reuse objects across clean builds.
find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(FXR_WERROR "Treat warnings as errors (on under CI)" OFF)
option(FXR_BUILD_TESTS "Build the GoogleTest suite" ON)
option(FXR_BUILD_BENCH "Build the benchmark binaries (scripts/bench.sh)" ON)
# -DFXR_SANITIZE=address,undefined builds everything with ASan and UBSan (any
# -fsanitize list works); a finding stops the program (no recovery), so a test
# under it fails. -DFXR_FUZZ=ON (clang) adds libFuzzer's coverage to every
# module and builds the fuzz targets of tests/fuzz (see the README).
set(FXR_SANITIZE "" CACHE STRING "Sanitizers to build everything with, e.g. address,undefined")
option(FXR_FUZZ "Build the libFuzzer targets (clang)" OFF)
if(FXR_SANITIZE)
  add_compile_options(-fsanitize=${FXR_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer -g1)
  add_link_options(-fsanitize=${FXR_SANITIZE})
endif()
if(FXR_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "FXR_FUZZ needs clang's libFuzzer: configure with -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
set(FXR_ICT_ARCHIVE "${CMAKE_SOURCE_DIR}/../shared/assets/ict-facekit.tar.xz"
    CACHE FILEPATH "ICT-FaceKit archive or clone used by the tests")

# One interface target carries the warning policy; every module links it privately.
add_library(fxr_warnings INTERFACE)
target_compile_options(fxr_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow
                       -Wnon-virtual-dtor -Wold-style-cast -Wcast-align -Wunused
                       -Woverloaded-virtual -Wdouble-promotion
                       -Wformat=2 -Wimplicit-fallthrough)
if(FXR_WERROR AND NOT FXR_SANITIZE)  # instrumented code draws false warnings from GCC
  target_compile_options(fxr_warnings INTERFACE -Werror)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(LibArchive REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio calib3d dnn)
find_package(dlib REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(embree 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(Torch REQUIRED)
find_package(Protobuf REQUIRED)  # before ONNX (design brief)
find_package(ONNX REQUIRED)

add_subdirectory(core)
add_subdirectory(render)
add_subdirectory(face)
add_subdirectory(datagen)
add_subdirectory(train)
if(FXR_FUZZ)
  # The fuzz build is the loaders and the fuzz targets (train/CMakeLists.txt says why).
  add_subdirectory(tests/fuzz)
  return()
endif()
add_subdirectory(rig)
add_subdirectory(retarget)
add_subdirectory(view)
add_subdirectory(cli)
if(FXR_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# `cmake --install build --prefix P`: P/bin/fxr finds these through
# core/resources (P/share/fxr), from any folder.
install(DIRECTORY configs/ DESTINATION share/fxr/configs)
install(FILES scripts/reference_train.py DESTINATION share/fxr/scripts)
install(FILES view/page/index.html DESTINATION share/fxr/view/page)
install(FILES data/viewer/viewer.js DESTINATION share/fxr/data/viewer OPTIONAL)  # scripts/fetch_viewer.sh

if(FXR_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
