# Accuracy against time (issue 7): error-estimate honesty, stop conditions, ETA, progress, convergence.
add_executable(test_accuracy main.cpp honesty_test.cpp convergence_test.cpp)
target_link_libraries(test_accuracy PRIVATE renderer::render Catch2::Catch2)
target_include_directories(test_accuracy PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(test_accuracy PRIVATE LUCENT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
catch_discover_tests(test_accuracy PROPERTIES LABELS accuracy)
