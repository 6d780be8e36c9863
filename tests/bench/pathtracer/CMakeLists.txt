# The path tracer on the Cornell box: paths/s, rays/s and relative error at 16/64/256 spp.
#   build/bin/bench_pathtracer [scene.json | --builtin] [--threads N] [--ref-spp N] [--res N]
add_executable(bench_pathtracer bench_pathtracer.cpp)
target_link_libraries(bench_pathtracer PRIVATE renderer::render)
target_compile_definitions(bench_pathtracer PRIVATE LUCENT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
