# The path tracer on the Cornell box: Lucent's paths/s and rays/s at 1 and N threads with the two-process
# control, raw Embree on the same ray mix (EmbreeRays.cpp), and the relative error at 16/64/256 spp.
#   build/bin/bench_pathtracer [scene.json | --builtin] [--threads N] [--res N] [--spp N] [--repeat N]
#     noise per sample (NoisePerSample.cpp): [--noise-only | --noise-skip] [--noise-ref-spp N (16384)]
#     [--noise-res N (256)] [--noise-seeds N (2)] [--noise-cache DIR (<build>/bench-cache)]
file(GLOB _bench_pathtracer_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(bench_pathtracer ${_bench_pathtracer_sources})
target_link_libraries(bench_pathtracer PRIVATE renderer::render embree)
target_include_directories(bench_pathtracer PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(bench_pathtracer PRIVATE LUCENT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                    LUCENT_BINARY_DIR="${PROJECT_BINARY_DIR}")
if(LUCENT_TESTS)
  # The Embree-only yardstick traces Lucent's ray mix (test/embree_mix_test.cpp; ~0.5 s).
  add_executable(test_bench_pathtracer test/embree_mix_test.cpp EmbreeRays.cpp)
  target_link_libraries(test_bench_pathtracer PRIVATE renderer::render embree lucent_catch_main)
  target_include_directories(test_bench_pathtracer PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(test_bench_pathtracer PRIVATE LUCENT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  catch_discover_tests(test_bench_pathtracer EXTRA_ARGS -w NoTests)
endif()
