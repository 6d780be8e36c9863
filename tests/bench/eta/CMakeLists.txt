# Honest ETA of target_error jobs (issue 29 §4): the table in docs/accuracy.md.
#   build/bin/bench_eta --out docs/accuracy.md   (14 jobs, ~2 min of a 2-core machine)
#   build/bin/bench_eta --quick                  (2 tiny jobs)
add_executable(bench_eta bench_eta.cpp)
target_link_libraries(bench_eta PRIVATE renderer::render)
target_include_directories(bench_eta PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(bench_eta PRIVATE LUCENT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
if(LUCENT_TESTS)
  # Smoke test: two tiny jobs make the table (never asserts accuracy: that is the benchmark's figure).
  add_test(NAME bench_eta_quick COMMAND bench_eta --quick --out ${CMAKE_CURRENT_BINARY_DIR}/quick/eta.md)
  set_tests_properties(bench_eta_quick PROPERTIES LABELS "bench;smoke;accuracy" TIMEOUT 60)
endif()
