# The Python client is a package (pyproject.toml; its stubs are generated from proto/
# when the wheel is built). Its test builds the wheel, installs it into a fresh virtual
# environment and runs everything there, outside the checkout (tests/package_test.sh).
# In the optimized build only: it checks the package; the sanitizer build's server is
# exercised by the C++ tests (28 s of the sanitizer build's test time saved).
if(OPPORTUNE_BUILD_TESTS AND NOT OPPORTUNE_SANITIZE)
  add_test(NAME python_client_test
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tests/package_test.sh ${PROJECT_SOURCE_DIR}
            $<TARGET_FILE:opportune-server>)
  set_tests_properties(python_client_test PROPERTIES TIMEOUT 600 LABELS slow)
endif()
