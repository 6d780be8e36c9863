# The path tracer on the Cornell box: paths/s, rays/s and relative error at 16/64/256 spp.
#   build/bin/bench_pathtracer [scene.json | --builtin] [--threads N] [--ref-spp N] [--res N]
#     noise per sample (NoisePerSample.cpp): [--noise-only | --noise-skip] [--noise-ref-spp N (16384)]
#     [--noise-res N (256)] [--noise-seeds N (2)] [--noise-cache DIR (<build>/bench-cache)]
add_executable(bench_pathtracer bench_pathtracer.cpp NoisePerSample.cpp)
target_link_libraries(bench_pathtracer PRIVATE renderer::render)
target_include_directories(bench_pathtracer PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(bench_pathtracer PRIVATE LUCENT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                    LUCENT_BINARY_DIR="${PROJECT_BINARY_DIR}")
