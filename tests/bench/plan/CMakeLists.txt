# Time saved by effect planning: --plan auto against --plan full on the example scenes and a few
# plan-sensitive scenes, alternating in one run, median of several runs.
#   build/bin/bench_plan [--runs N] [--spp N] [--threads N] [--scenes DIR] [--only NAME]
add_executable(bench_plan bench_plan.cpp)
target_link_libraries(bench_plan PRIVATE renderer::render)
target_compile_definitions(bench_plan PRIVATE LUCENT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
