# Raster throughput against Mesa's llvmpipe (OSMesa) on the same mesh, in the same run.
add_executable(bench_raster bench_raster.cpp)
target_link_libraries(bench_raster PRIVATE renderer::raster renderer::geometry)

pkg_check_modules(OSMESA IMPORTED_TARGET osmesa)
if(OSMESA_FOUND)
  add_executable(bench_osmesa bench_osmesa.cpp)
  target_link_libraries(bench_osmesa PRIVATE PkgConfig::OSMESA)
  target_compile_options(bench_osmesa PRIVATE -Wall -Wextra)
  add_dependencies(bench_raster bench_osmesa)
  target_compile_definitions(bench_raster PRIVATE LUCENT_BENCH_OSMESA="$<TARGET_FILE:bench_osmesa>")
endif()
