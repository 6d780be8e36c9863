# Accuracy against time (issue 7): error-estimate honesty, stop conditions, ETA, progress, convergence.
add_executable(test_accuracy honesty_test.cpp convergence_test.cpp)
target_link_libraries(test_accuracy PRIVATE renderer::render lucent_catch_main)
target_include_directories(test_accuracy PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(test_accuracy PRIVATE LUCENT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
catch_discover_tests(test_accuracy PROPERTIES LABELS accuracy)
