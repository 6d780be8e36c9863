add_executable(test_shading bsdf_chi2_test.cpp bsdf_test.cpp frame_test.cpp lights_test.cpp texture_test.cpp gltf_brdf_test.cpp
                            materials_test.cpp energy_test.cpp)
target_link_libraries(test_shading PRIVATE renderer::shading lucent_catch_main)
catch_discover_tests(test_shading TEST_PREFIX "shading.")
