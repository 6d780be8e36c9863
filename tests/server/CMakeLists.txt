# Server tests: every test case starts its own lucentd (tests/server/ServerFixture) on a free loopback port
# with its own --data folder.
# The fixture is compiled once and linked by test_server, test_openapi and bench_server.
add_library(lucent_server_fixture STATIC ServerFixture.cpp)
target_link_libraries(lucent_server_fixture PUBLIC lucent_warnings PkgConfig::HTTPLIB nlohmann_json::nlohmann_json
                      Threads::Threads)
target_compile_definitions(lucent_server_fixture PRIVATE LUCENTD_PATH="$<TARGET_FILE:lucentd>")
find_package(OpenSSL REQUIRED)
add_executable(test_server api_test.cpp bad_input_test.cpp restart_test.cpp load_test.cpp checkpoint_test.cpp
               abuse_test.cpp blob_api_test.cpp storage_test.cpp memory_budget_test.cpp)
target_link_libraries(test_server PRIVATE lucent_warnings lucent_jobs lucent_catch_main lucent_server_fixture
                      PkgConfig::HTTPLIB nlohmann_json::nlohmann_json Threads::Threads OpenSSL::Crypto SQLite::SQLite3)
target_compile_definitions(test_server PRIVATE LUCENTD_PATH="$<TARGET_FILE:lucentd>"
                           LUCENT_CLI_PATH="$<TARGET_FILE:lucent>" LUCENT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(test_server lucentd lucent)
# Issue 26's tests, added apart so that the list above stays as other branches edit it: the
# assimp-testmodels sweep; `lucent submit` uploads, in a tree with the blob store whose routes they drive.
target_sources(test_server PRIVATE model_sweep_test.cpp)
# Adaptive sampling's status fields (issue 29 part 2).
target_sources(test_server PRIVATE adaptive_status_test.cpp)
target_compile_definitions(test_server PRIVATE LUCENT_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data")
if(EXISTS ${PROJECT_SOURCE_DIR}/server/assets/CMakeLists.txt)
  target_sources(test_server PRIVATE submit_upload_test.cpp)
endif()
# render.denoise through the API (issue 29).
target_sources(test_server PRIVATE denoise_api_test.cpp)
catch_discover_tests(test_server EXTRA_ARGS -w NoTests TEST_PREFIX "server: " PROPERTIES TIMEOUT 120)

# The compose file and deploy/run.sh must describe the same service (no Docker engine on CI machines).
find_package(Python3 COMPONENTS Interpreter)
if(Python3_FOUND)
  add_test(NAME deploy_compose_matches_run_sh
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/compose_test.py ${PROJECT_SOURCE_DIR}/deploy)
  add_test(NAME python_client_example
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/python_client_test.py
                   $<TARGET_FILE:lucentd> ${PROJECT_SOURCE_DIR}/client/python)
  set_tests_properties(python_client_example PROPERTIES TIMEOUT 60)
  # Connection floods and the submission rate limit (issue 16); figures in docs/api.md. The flood test
  # holds up to 4 000 sockets and measures latencies: it runs alone (RUN_SERIAL).
  set(LUCENT_FLOOD_ARGS "")
  if(LUCENT_SANITIZE)
    set(LUCENT_FLOOD_ARGS --sanitized)
  endif()
  add_test(NAME server_connection_floods
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/flood_test.py $<TARGET_FILE:lucentd>
                   ${LUCENT_FLOOD_ARGS})
  set_tests_properties(server_connection_floods PROPERTIES TIMEOUT 240 RUN_SERIAL TRUE)
  # A full disk end to end (issue 27): --data on a 3 MiB tmpfs; skipped (exit 77) where mounting is not
  # allowed (it needs root, as CI has). ~9 s.
  add_test(NAME server_disk_full
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/disk_full_test.py $<TARGET_FILE:lucentd>
                   ${PROJECT_SOURCE_DIR}/scenes)
  set_tests_properties(server_disk_full PROPERTIES TIMEOUT 120 SKIP_RETURN_CODE 77)
  # A job that kills its lucentd every time, lucentd restarted after each death (issue 27): failed
  # after its 3 attempts, the job behind it done. ~6 s.
  add_test(NAME server_poison_job
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/poison_test.py $<TARGET_FILE:lucentd>)
  set_tests_properties(server_poison_job PROPERTIES TIMEOUT 120)
  # A full disk under the blob store (a tmpfs in a private mount namespace): 507, nothing left (issue 26).
  add_test(NAME server_blob_disk_full
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/blob_disk_full_test.py $<TARGET_FILE:lucentd>)
  set_tests_properties(server_blob_disk_full PROPERTIES TIMEOUT 60 SKIP_RETURN_CODE 77)
  add_test(NAME server_rate_limit
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/rate_limit_test.py $<TARGET_FILE:lucentd>)
  set_tests_properties(server_rate_limit PROPERTIES TIMEOUT 240)
endif()
