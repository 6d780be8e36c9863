# The Python client package (client/python): installed into a fresh venv offline, then its pytest suite
# against a real lucentd (tests/python/*.py).
if(TARGET lucentd AND TARGET lucent)
  add_test(NAME python_client_venv_install
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/venv_install_test.sh $<TARGET_FILE:lucentd>
                   $<TARGET_FILE:lucent> ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/venv-test)
  set_tests_properties(python_client_venv_install PROPERTIES TIMEOUT 300 LABELS clients)
endif()
