add_executable(test_denoise denoiser_test.cpp render_denoise_test.cpp)
target_link_libraries(test_denoise PRIVATE renderer::render lucent_catch_main)
catch_discover_tests(test_denoise EXTRA_ARGS -w NoTests TEST_PREFIX "denoise.")
