# The web page is plain HTML+JS in web/; it is embedded into lucentd at build time (no build step for
# the page itself, no files to deploy next to the binary). The OpenAPI source document is embedded the
# same way; its paths are generated at run time from the route table (OpenApi.cpp).
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/web/index.html LUCENT_WEB_PAGE)
# The page's drag-and-drop uploads live in their own file, inlined where index.html loads them.
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/web/upload.js LUCENT_WEB_UPLOAD_JS)
string(REPLACE "<script src=\"upload.js\"></script>" "<script>\n${LUCENT_WEB_UPLOAD_JS}</script>" LUCENT_WEB_PAGE
       "${LUCENT_WEB_PAGE}")
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/WebPage.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/WebPage.cpp @ONLY)
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/openapi/lucentd.openapi.json LUCENT_OPENAPI_SOURCE)
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/OpenApiSource.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/OpenApiSource.cpp @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/web/index.html
             ${CMAKE_CURRENT_SOURCE_DIR}/web/upload.js ${CMAKE_CURRENT_SOURCE_DIR}/openapi/lucentd.openapi.json)

# Routes (transport-free, fuzzed) and the httplib adapter are separate targets so the fuzzer links no
# sockets.
add_library(lucent_routes STATIC Routes.cpp RouteTable.cpp BlobRoutes.cpp OpenApi.cpp ${CMAKE_CURRENT_BINARY_DIR}/WebPage.cpp
            ${CMAKE_CURRENT_BINARY_DIR}/OpenApiSource.cpp)
target_link_libraries(lucent_routes PUBLIC lucent_api lucent_jobs PRIVATE nlohmann_json::nlohmann_json)

add_library(lucent_http STATIC HttpServer.cpp HttpBlobSource.cpp ConnectionReactor.cpp RateLimiter.cpp)
target_link_libraries(lucent_http PUBLIC lucent_routes PRIVATE PkgConfig::HTTPLIB)
