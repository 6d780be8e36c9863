# What accuracy costs in time (issue 7): writes docs/accuracy.md and docs/accuracy/*.svg.
#   tests/bench/accuracy/run.sh            (full run, ~10 min of a 2-core machine)
#   build/bin/bench_accuracy --quick --check --out /tmp/accuracy.md   (smoke size)
add_executable(bench_accuracy bench_accuracy.cpp)
target_link_libraries(bench_accuracy PRIVATE renderer::render)
target_include_directories(bench_accuracy PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(bench_accuracy PRIVATE LUCENT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                  LUCENT_BINARY_DIR="${PROJECT_BINARY_DIR}")
if(LUCENT_TESTS)
  # Smoke test: the quick size produces every table and plot (never asserts speed or accuracy).
  add_test(NAME bench_accuracy_quick
           COMMAND bench_accuracy --quick --check --out ${CMAKE_CURRENT_BINARY_DIR}/quick/accuracy.md
                   --cache ${CMAKE_CURRENT_BINARY_DIR}/quick/cache)
  set_tests_properties(bench_accuracy_quick PROPERTIES LABELS "bench;smoke;accuracy" TIMEOUT 120)
endif()
