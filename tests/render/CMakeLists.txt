add_executable(test_render session_test.cpp plan_test.cpp spot_light_test.cpp eta_test.cpp adaptive_test.cpp)
target_link_libraries(test_render PRIVATE renderer::render lucent_catch_main)
catch_discover_tests(test_render EXTRA_ARGS -w NoTests)
