# The job layer: the queue interface, worker pool, result store, metrics (this folder), the embedded
# queue on SQLite (embedded/), and the Redis farm (redis/, its own library so that hiredis links only there).
file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/embedded/*.cpp)
add_library(lucent_jobs STATIC ${_src})
target_link_libraries(lucent_jobs PUBLIC lucent_warnings lucent_api lucent_assets renderer::render Threads::Threads
                      PRIVATE SQLite::SQLite3 nlohmann_json::nlohmann_json)
add_subdirectory(redis)
