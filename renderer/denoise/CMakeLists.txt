# Sources are globbed so that adding a file needs no CMake edit.
file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
lucent_library(denoise SOURCES ${_src} DEPS renderer::image)
# The hot loops compare floats (weights clamped at 0, max of two): without trapping math GCC may turn
# those into vector min/max instead of branches, which is what lets them vectorise. Nothing here relies
# on floating-point exceptions.
target_compile_options(lucent_denoise PRIVATE -fno-trapping-math)
