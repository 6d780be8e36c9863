# Files written by other tools (Blender glTF, exporters' OBJ/MTL) rendered end to end, and scale invariance.
add_executable(test_import gltf_render_test.cpp gltf_lights_test.cpp obj_render_test.cpp scale_test.cpp
               material_maps_test.cpp manifest_render_test.cpp blender_room_test.cpp gltf_material_ext_test.cpp)
target_link_libraries(test_import PRIVATE renderer::render renderer::scene renderer::geometry renderer::image
                      nlohmann_json::nlohmann_json lucent_catch_main)
target_compile_definitions(test_import PRIVATE LUCENT_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data")
catch_discover_tests(test_import EXTRA_ARGS -w NoTests TEST_PREFIX "import: ")
