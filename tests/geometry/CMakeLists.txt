add_executable(test_geometry
  bezier_test.cpp
  curve_test.cpp
  loop_test.cpp
  qem_test.cpp
  gltf_test.cpp
  degenerate_test.cpp
  garbage_test.cpp
  camera_depth_test.cpp
  gltf_corpus_test.cpp)
target_link_libraries(test_geometry PRIVATE renderer::geometry lucent_catch_main)
target_compile_definitions(test_geometry PRIVATE LUCENT_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data")
catch_discover_tests(test_geometry EXTRA_ARGS -w NoTests)
