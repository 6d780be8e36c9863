# Sources are globbed so that adding a file needs no CMake edit.
file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
lucent_library(trace SOURCES ${_src} DEPS renderer::shading renderer::image)
if(TARGET lucent_trace AND NOT "${_src}" STREQUAL "")
  target_link_libraries(lucent_trace PRIVATE embree)
endif()
