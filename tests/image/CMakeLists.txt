add_executable(test_image film_test.cpp film_features_test.cpp imageio_test.cpp metrics_test.cpp colorspace_test.cpp)
target_link_libraries(test_image PRIVATE renderer::image PkgConfig::OIIO lucent_catch_main)
catch_discover_tests(test_image EXTRA_ARGS -w NoTests TEST_PREFIX "image.")
