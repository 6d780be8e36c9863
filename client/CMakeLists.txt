file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(lucent ${_src})
# OpenSSL's EVP SHA-256 names uploaded files by content (libssl-dev, deploy/deps.sh).
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
target_link_libraries(lucent PRIVATE lucent_warnings renderer::render CLI11::CLI11 PkgConfig::HTTPLIB
                      nlohmann_json::nlohmann_json OpenSSL::Crypto)
