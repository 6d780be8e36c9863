# Sources are globbed so that adding a file needs no CMake edit.
file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
lucent_library(image SOURCES ${_src} DEPS renderer::core)
if(TARGET lucent_image AND NOT "${_src}" STREQUAL "")
  target_link_libraries(lucent_image PRIVATE PkgConfig::OIIO)
endif()
