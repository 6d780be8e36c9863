foreach(dir api assets jobs http)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp AND TARGET lucent_http)
  add_executable(lucentd main.cpp)
  target_link_libraries(lucentd PRIVATE lucent_http lucent_jobs lucent_redis CLI11::CLI11)
endif()

# libFuzzer over the job routes (tests/fuzz/http_fuzzer.cpp): -DLUCENT_FUZZ=ON with clang only.
#   build-fuzz/bin/http_fuzzer -max_total_time=600 -max_len=65536 tests/fuzz/corpus/http
if(LUCENT_FUZZ AND CMAKE_CXX_COMPILER_ID MATCHES "Clang" AND TARGET lucent_routes)
  foreach(lib lucent_api lucent_jobs lucent_routes)
    target_compile_options(${lib} PRIVATE -fsanitize=fuzzer-no-link)
  endforeach()
  add_executable(http_fuzzer ${PROJECT_SOURCE_DIR}/tests/fuzz/http_fuzzer.cpp)
  target_link_libraries(http_fuzzer PRIVATE lucent_routes)
  target_compile_options(http_fuzzer PRIVATE -fsanitize=fuzzer)
  target_link_options(http_fuzzer PRIVATE -fsanitize=fuzzer)
  if(LUCENT_TESTS)
    # A bounded run in CI: replays the committed corpus, then explores for 60 s.
    add_test(NAME fuzz_http COMMAND http_fuzzer -max_total_time=60 -max_len=65536 -timeout=10
             ${PROJECT_SOURCE_DIR}/tests/fuzz/corpus/http)
    # deploy/fuzz.sh runs it (with the other fuzzers, bounded); deploy/sanitize.sh's ctest skips the label.
    set_tests_properties(fuzz_http PROPERTIES LABELS fuzz)
  endif()
endif()
