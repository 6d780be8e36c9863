# One worker's rendering of a big frame split as the Redis farm splits it (tiles x sample ranges, each
# unit on top of its tile's film, deserialized and serialized as the spool does) against `lucent render`'s
# passes over the whole frame, in one process on one thread, CPU seconds by phase (docs/scale-out.md).
#   build/bin/bench_units [--size WxH] [--spp N] [--tile N] [--range N] [--rounds N] [--pair 0|1]
#                         [--mode both|tiles|frame|probe|all]
add_executable(bench_units bench_units.cpp)
target_link_libraries(bench_units PRIVATE renderer::render)
target_include_directories(bench_units PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(bench_units PRIVATE LUCENT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
