file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(FILTER _src EXCLUDE REGEX "/Redis[^/]*\\.cpp$")  # lucent_redis, see RedisQueue.cmake
add_library(lucent_jobs STATIC ${_src})
target_link_libraries(lucent_jobs PUBLIC lucent_warnings lucent_api renderer::render Threads::Threads
                      PRIVATE SQLite::SQLite3 nlohmann_json::nlohmann_json)
include(${CMAKE_CURRENT_SOURCE_DIR}/RedisQueue.cmake)
