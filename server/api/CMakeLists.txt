file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(lucent_api STATIC ${_src})
target_link_libraries(lucent_api PUBLIC lucent_warnings PRIVATE nlohmann_json::nlohmann_json)
