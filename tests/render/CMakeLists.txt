add_executable(test_render main.cpp session_test.cpp plan_test.cpp)
target_link_libraries(test_render PRIVATE renderer::render Catch2::Catch2)
catch_discover_tests(test_render)
