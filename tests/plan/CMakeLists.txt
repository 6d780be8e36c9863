# Issue 6: the effect planner's skip rules, each shown not to change the image and to save its work;
# mode auto; the plan in --stats (also end to end through the `lucent` binary).
add_executable(test_plan rules_test.cpp mode_test.cpp cli_test.cpp)
target_link_libraries(test_plan PRIVATE renderer::render renderer::image nlohmann_json::nlohmann_json lucent_catch_main)
target_include_directories(test_plan PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(test_plan PRIVATE LUCENT_CLI_PATH="$<TARGET_FILE:lucent>")
add_dependencies(test_plan lucent)
catch_discover_tests(test_plan EXTRA_ARGS -w NoTests)
