# The denoiser against references (issue 29): error of raw / preview / NFOR, estimates, time per Mpx,
# PNGs to look at.
#   build/bin/bench_denoise [--scene PATH]... [--spp 16,64] [--ref-spp 4096] [--out DIR]
add_executable(bench_denoise bench_denoise.cpp)
target_link_libraries(bench_denoise PRIVATE renderer::render)
target_include_directories(bench_denoise PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(bench_denoise PRIVATE LUCENT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                 LUCENT_BINARY_DIR="${PROJECT_BINARY_DIR}")
