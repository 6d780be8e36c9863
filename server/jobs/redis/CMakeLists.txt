# The Redis queue (the farm): its own library, so that hiredis links only here.
# zlib (Debian's zlib1g-dev): the compressed final tile pixels Redis keeps durably.
find_package(ZLIB REQUIRED)
file(GLOB _redis_src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(lucent_redis STATIC ${_redis_src})
target_link_libraries(lucent_redis
  PUBLIC lucent_warnings lucent_api lucent_jobs renderer::render renderer::image Threads::Threads
  PRIVATE PkgConfig::HIREDIS ZLIB::ZLIB nlohmann_json::nlohmann_json)
