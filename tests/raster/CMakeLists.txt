add_executable(test_raster core_test.cpp pipeline_test.cpp modes_test.cpp)
target_link_libraries(test_raster PRIVATE renderer::raster renderer::render renderer::geometry lucent_catch_main)
catch_discover_tests(test_raster EXTRA_ARGS -w NoTests)
