# The OpenAPI document: drift against the route table and the scene parser, a live route walk (Catch2),
# and the npm validators (Redocly lint; Ajv over docs/api.md's examples and live responses).
add_executable(test_openapi openapi_test.cpp)
target_link_libraries(test_openapi PRIVATE lucent_warnings Catch2::Catch2 lucent_catch_main lucent_routes lucent_server_fixture
                      PkgConfig::HTTPLIB nlohmann_json::nlohmann_json Threads::Threads)
target_compile_definitions(test_openapi PRIVATE LUCENTD_PATH="$<TARGET_FILE:lucentd>"
                           LUCENT_CLI_PATH="$<TARGET_FILE:lucent>")
add_dependencies(test_openapi lucentd)
catch_discover_tests(test_openapi EXTRA_ARGS -w NoTests PROPERTIES TIMEOUT 120)

# Validators from the npm registry, pinned by package-lock.json and installed with `npm ci` into the
# build tree (reused while the lock file is unchanged). deploy/deps.sh installs node and npm; without
# them the test skips (77) outside CI and fails in CI.
add_test(NAME openapi_validators
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_openapi_checks.sh $<TARGET_FILE:lucentd>
                 ${CMAKE_BINARY_DIR}/openapi-node ${PROJECT_SOURCE_DIR}/docs/api.md ${CMAKE_CURRENT_BINARY_DIR})
# COST: a fresh tree has no timing history; the long tests start first so none ends the run alone.
set_tests_properties(openapi_validators PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600 COST 30)
