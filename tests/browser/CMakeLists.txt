# Browser test of the web preview: Playwright (playwright-core from npm, installed into the build tree on
# first run) drives Debian's chromium headless. Skipped (exit 77) only when chromium is absent.
find_program(NODE_EXECUTABLE node)
find_program(NPM_EXECUTABLE npm)
if(NODE_EXECUTABLE AND NPM_EXECUTABLE AND TARGET lucentd)
  add_test(NAME browser_preview
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_browser_test.sh $<TARGET_FILE:lucentd>
                   ${CMAKE_BINARY_DIR}/browser-node ${CMAKE_CURRENT_BINARY_DIR})
  # Files dropped on the page: hashed in the browser, uploaded when missing, submitted (issue 26).
  add_test(NAME browser_drop
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_browser_test.sh $<TARGET_FILE:lucentd>
                   ${CMAKE_BINARY_DIR}/browser-node ${CMAKE_CURRENT_BINARY_DIR} drop_test.mjs)
  # Both may install playwright-core into the one NODE_DIR on a first run.
  set_tests_properties(browser_preview browser_drop PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300 COST 15
                       RESOURCE_LOCK browser_node)
  set_tests_properties(browser_drop PROPERTIES LABELS clients)
endif()
