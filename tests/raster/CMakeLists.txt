add_executable(test_raster main_test.cpp core_test.cpp pipeline_test.cpp modes_test.cpp)
target_link_libraries(test_raster PRIVATE renderer::raster renderer::render renderer::geometry Catch2::Catch2)
catch_discover_tests(test_raster)
