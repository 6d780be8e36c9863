add_executable(test_trace analytic_test.cpp robustness_test.cpp sampler_camera_test.cpp)
target_link_libraries(test_trace PRIVATE renderer::trace lucent_catch_main)
catch_discover_tests(test_trace EXTRA_ARGS -w NoTests)
