# Accuracy against time (issue 7): error-estimate honesty, stop conditions, ETA, progress, convergence.
add_executable(test_accuracy honesty_test.cpp convergence_test.cpp)
target_link_libraries(test_accuracy PRIVATE renderer::render lucent_catch_main)
target_include_directories(test_accuracy PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(test_accuracy PRIVATE LUCENT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
catch_discover_tests(test_accuracy EXTRA_ARGS -w NoTests TEST_SPEC "~[eta]~[.]" PROPERTIES LABELS accuracy)
# ETA predictions time a 2-thread job: a test started beside it takes a core for part of the job and
# the rate measured at 25 % no longer predicts the rest (seen in CI: predicted 2.3 s, actual 1.15 s).
catch_discover_tests(test_accuracy EXTRA_ARGS -w NoTests TEST_SPEC "[eta]" PROPERTIES LABELS accuracy RUN_SERIAL TRUE)
