file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(lucent ${_src})
target_link_libraries(lucent PRIVATE lucent_warnings renderer::render CLI11::CLI11 PkgConfig::HTTPLIB
                      nlohmann_json::nlohmann_json)
