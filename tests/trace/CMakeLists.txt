add_executable(test_trace main.cpp analytic_test.cpp robustness_test.cpp sampler_camera_test.cpp)
target_link_libraries(test_trace PRIVATE renderer::trace Catch2::Catch2)
catch_discover_tests(test_trace)
