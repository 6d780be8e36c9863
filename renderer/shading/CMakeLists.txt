# Sources are globbed so that adding a file needs no CMake edit.
file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
lucent_library(shading SOURCES ${_src} DEPS renderer::scene renderer::image)
# The generator of GgxTables.cpp (checked in; run by hand, see the program's header).
add_executable(make_ggx_tables EXCLUDE_FROM_ALL tables/make_ggx_tables.cpp)
target_link_libraries(make_ggx_tables PRIVATE Threads::Threads)
