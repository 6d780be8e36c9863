# Adaptive against uniform sampling (issue 29 part 2): equal sample budget and equal time against a
# high-spp reference, with PNGs of the images, the per-pixel spp and the error.
#   build/bin/bench_adaptive --scene scenes/materials.json --out adaptive-bench
add_executable(bench_adaptive bench_adaptive.cpp)
target_link_libraries(bench_adaptive PRIVATE renderer::render)
target_include_directories(bench_adaptive PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(bench_adaptive PRIVATE LUCENT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                  LUCENT_BINARY_DIR="${PROJECT_BINARY_DIR}")
