# End-to-end tests of the `lucent` binary (exit codes, error lines, --stats), run as a subprocess.
add_executable(test_cli render_cli_test.cpp)
target_link_libraries(test_cli PRIVATE lucent_warnings lucent_catch_main nlohmann_json::nlohmann_json)
target_compile_definitions(test_cli PRIVATE LUCENT_CLI_PATH="$<TARGET_FILE:lucent>")
add_dependencies(test_cli lucent)
catch_discover_tests(test_cli EXTRA_ARGS -w NoTests)
