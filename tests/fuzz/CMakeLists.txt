# Fuzz targets, one per loader of a user's file (see the README, "Fuzzing").
# In the fuzz build (-DFXR_FUZZ=ON, clang) each links libFuzzer; in any other
# build it links replay_main.cpp and is a test that runs it once on every
# input kept: the minimised corpus (corpus/NAME) and what once failed
# (findings/NAME). CI runs those tests in the sanitizer build.
set(FXR_FUZZ_TARGETS character ict_archive ict_obj identity_json datagen_config render_config train_config
    regions reasonable dataset pose_bank conventions run_model_json checkpoint)
foreach(name IN LISTS FXR_FUZZ_TARGETS)
  add_executable(fuzz_${name} fuzz_${name}.cpp)
  target_link_libraries(fuzz_${name} PRIVATE fxr_core fxr_render fxr_datagen fxr_train fxr_warnings yaml-cpp)
  target_compile_definitions(fuzz_${name} PRIVATE FXR_CONFIGS_DIR="${PROJECT_SOURCE_DIR}/configs"
                             FXR_FUZZ_RUN="${CMAKE_CURRENT_SOURCE_DIR}/run")
  if(FXR_FUZZ)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  else()
    target_sources(fuzz_${name} PRIVATE replay_main.cpp)
    set(dirs ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/findings/${name})
      list(APPEND dirs ${CMAKE_CURRENT_SOURCE_DIR}/findings/${name})
    endif()
    add_test(NAME fuzz_replay_${name} COMMAND fuzz_${name} ${dirs})
    set_tests_properties(fuzz_replay_${name} PROPERTIES LABELS sanitized ENVIRONMENT "${FXR_TEST_ENV}")
  endif()
endforeach()
# checkpoint: torch's parser, built as C++17 like train/checkpoint.cpp.
target_link_libraries(fuzz_checkpoint PRIVATE ${TORCH_LIBRARIES})
if(FXR_FUZZ)
  set_source_files_properties(fuzz_checkpoint.cpp PROPERTIES COMPILE_OPTIONS -std=c++17)
  # Writes the seed no test data provides (a tiny character).
  add_executable(seed_character seed_character.cpp)
  target_link_libraries(seed_character PRIVATE fxr_core fxr_warnings)
endif()
