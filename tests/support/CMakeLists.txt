# Catch2's main, built once and linked by every test executable that does not bring its own runner.
add_library(lucent_catch_main STATIC catch_main.cpp)
target_link_libraries(lucent_catch_main PUBLIC Catch2::Catch2)
