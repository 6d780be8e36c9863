add_executable(test_shading bsdf_chi2_test.cpp bsdf_test.cpp frame_test.cpp lights_test.cpp texture_test.cpp gltf_brdf_test.cpp
                            materials_test.cpp energy_test.cpp compact_texture_test.cpp)
# OIIO: compact_texture_test writes 8-bit, 16-bit, grey and RGBA files of its own.
target_link_libraries(test_shading PRIVATE renderer::shading lucent_catch_main PkgConfig::OIIO)
catch_discover_tests(test_shading EXTRA_ARGS -w NoTests TEST_PREFIX "shading.")
