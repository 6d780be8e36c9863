# Sources are globbed so that adding a file needs no CMake edit.
file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
lucent_library(render SOURCES ${_src} DEPS renderer::trace renderer::raster renderer::denoise)
