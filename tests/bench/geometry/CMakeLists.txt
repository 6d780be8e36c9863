add_executable(bench_geometry bench_geometry.cpp)
target_link_libraries(bench_geometry PRIVATE renderer::geometry)
