# Sources are globbed so that adding a file needs no CMake edit.
file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
lucent_library(geometry SOURCES ${_src} DEPS renderer::core)
if(TARGET lucent_geometry AND NOT "${_src}" STREQUAL "")
  target_link_libraries(lucent_geometry PRIVATE tinyobjloader::tinyobjloader)
endif()
# glTF 2.0 import: Debian's libtinygltf ships the implementation compiled (libtinygltf.so), so no
# .cpp defines TINYGLTF_IMPLEMENTATION; stb_image is inside that library.
if(TARGET lucent_geometry AND NOT "${_src}" STREQUAL "")
  target_link_libraries(lucent_geometry PRIVATE TinyGLTF::TinyGLTF)
  # GltfFiles.cpp reads a glTF document's buffers, views and images before tinygltf does.
  target_link_libraries(lucent_geometry PRIVATE nlohmann_json::nlohmann_json)
endif()
