# Server figures (printed, never asserted): submission latency under 50 concurrent clients, time to the
# first partial image of a 256x256 path job, server overhead against `lucent render` of the same scene.
#   build/bin/bench_server
if(TARGET lucentd AND TARGET lucent)
  add_executable(bench_server server_bench.cpp)
  target_link_libraries(bench_server PRIVATE lucent_warnings lucent_server_fixture PkgConfig::HTTPLIB nlohmann_json::nlohmann_json
                        Threads::Threads)
  target_compile_definitions(bench_server PRIVATE LUCENTD_PATH="$<TARGET_FILE:lucentd>"
                             LUCENT_CLI_PATH="$<TARGET_FILE:lucent>")
  add_dependencies(bench_server lucentd lucent)
endif()
