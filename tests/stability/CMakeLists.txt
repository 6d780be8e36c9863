# Scene-level numerical-hardness suite (issue 5): each case is a scene plus an assertion, end to end
# through the parser and the render facade where the scene format can express it.
add_executable(test_stability furnace_test.cpp scale_test.cpp degenerate_test.cpp extreme_test.cpp
               raster_test.cpp emission_test.cpp)
target_link_libraries(test_stability PRIVATE renderer::render renderer::scene lucent_catch_main)
target_compile_definitions(test_stability PRIVATE LUCENT_SCENES_DIR="${PROJECT_SOURCE_DIR}/scenes")
catch_discover_tests(test_stability EXTRA_ARGS -w NoTests TEST_PREFIX "stability: " PROPERTIES LABELS stability)
# GCC 12 reports -Wrestrict false positives inside libstdc++'s std::string operator+ (GCC PR 105329),
# which the JSON scene builders here use heavily.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(test_stability PRIVATE -Wno-restrict)
endif()
