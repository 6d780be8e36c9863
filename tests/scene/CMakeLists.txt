add_executable(test_scene
  parse_errors_test.cpp
  parse_valid_test.cpp
  transform_test.cpp
  obj_import_test.cpp
  gltf_shape_test.cpp
  example_scenes_test.cpp
  asset_manifest_test.cpp
  utf8_test.cpp)
target_link_libraries(test_scene PRIVATE renderer::scene renderer::geometry nlohmann_json::nlohmann_json lucent_catch_main)
# Example scenes and test assets are read from the source tree.
target_compile_definitions(test_scene PRIVATE
  LUCENT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
catch_discover_tests(test_scene EXTRA_ARGS -w NoTests TEST_PREFIX "scene: ")
