# The content-addressed blob store (issue 26): knows bytes, not jobs or scenes. SHA-256 from OpenSSL
# (Debian's libssl-dev), included only in BlobStore.cpp.
find_package(OpenSSL REQUIRED)
file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(lucent_assets STATIC ${_src})
target_link_libraries(lucent_assets PUBLIC lucent_warnings lucent_api Threads::Threads PRIVATE OpenSSL::Crypto)
