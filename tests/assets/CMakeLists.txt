# The blob store, the workers' blob cache and the store's garbage collection (issue 26), in process.
find_package(OpenSSL REQUIRED)
add_executable(test_assets blob_store_test.cpp blob_cache_test.cpp blob_collector_test.cpp)
target_link_libraries(test_assets PRIVATE lucent_assets lucent_jobs lucent_catch_main OpenSSL::Crypto Threads::Threads)
catch_discover_tests(test_assets EXTRA_ARGS -w NoTests TEST_PREFIX "assets: " PROPERTIES TIMEOUT 60)
