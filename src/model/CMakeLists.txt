# The learned model: LibTorch modules, losses, batching, checkpoints, ModelPredictor.
# Torch headers are expensive (~20 s per translation unit): they come from one precompiled
# header shared with src/train and the model tests.
cogdrive_module(model
  SOURCES src/network.cpp src/batch.cpp src/loss.cpp src/config.cpp src/checkpoint.cpp
          src/threads.cpp src/model_predictor.cpp src/synthetic_scene.cpp
  DEPS cogdrive::features cogdrive::predict nlohmann_json::nlohmann_json ${TORCH_LIBRARIES})
target_precompile_headers(cogdrive_model PRIVATE <torch/torch.h>)
if(OPENBLAS_LIBRARY)
  target_link_libraries(cogdrive_model PRIVATE ${OPENBLAS_LIBRARY})
  # Only threads.cpp needs the define; it skips the PCH so the PCH stays valid for the rest.
  set_source_files_properties(src/threads.cpp PROPERTIES SKIP_PRECOMPILE_HEADERS ON
                              COMPILE_DEFINITIONS COGDRIVE_HAVE_OPENBLAS)
endif()

# Torch-using tests: their own binary (the main test binary stays torch-free).
if(COGDRIVE_BUILD_TESTS)
  add_executable(cogdrive_model_tests torch_test/model_test.cpp torch_test/shipped_model_test.cpp
                 torch_test/distributed_test.cpp ${PROJECT_SOURCE_DIR}/tests/test_main.cpp)
  target_link_libraries(cogdrive_model_tests PRIVATE cogdrive_model cogdrive_train cogdrive::eval GTest::gtest)
  target_precompile_headers(cogdrive_model_tests REUSE_FROM cogdrive_model)
  # The shared header was compiled as a library's (-fPIC): compile this executable alike.
  set_target_properties(cogdrive_model_tests PROPERTIES POSITION_INDEPENDENT_CODE OFF)
  target_compile_options(cogdrive_model_tests PRIVATE -fPIC)
  set_source_files_properties(torch_test/shipped_model_test.cpp PROPERTIES SKIP_PRECOMPILE_HEADERS ON
                              COMPILE_DEFINITIONS "COGDRIVE_SOURCE_DIR=\"${PROJECT_SOURCE_DIR}\"")
  # The data folder comes through the environment: a compile definition would make the
  # shared precompiled header unusable for this target. The shipped-model test includes no
  # torch header: it skips the PCH and gets the source folder (models/) compiled in.
  enable_testing()  # this folder is configured before the top level's enable_testing()
  include(GoogleTest)
  gtest_discover_tests(cogdrive_model_tests DISCOVERY_TIMEOUT 60
                       PROPERTIES TIMEOUT 120 ENVIRONMENT "COGDRIVE_SHARED_DATA=${COGDRIVE_SHARED_DATA}")
  # The distributed tests run the CLI (`cogdrive train --nproc 2`, explicit ranks).
  if(TARGET cogdrive)
    add_dependencies(cogdrive_model_tests cogdrive)
  endif()
endif()
