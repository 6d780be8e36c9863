# The Blender add-on (client/blender), headless: Debian's blender against real lucentd servers whose
# --assets folders are empty (run_blender_test.py). Skipped (77) only where blender is not installed.
find_package(Python3 COMPONENTS Interpreter)
if(Python3_FOUND AND TARGET lucentd AND TARGET lucent)
  add_test(NAME blender_addon
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/run_blender_test.py $<TARGET_FILE:lucentd>
                   $<TARGET_FILE:lucent> ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/work)
  set_tests_properties(blender_addon PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600 LABELS clients)
endif()
