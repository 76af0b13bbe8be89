# The TypeScript client's test: from a scratch copy, npm ci, its tests against the real
# server, npm pack, and the tarball installed and used in a fresh project
# (tests/package_test.sh). In the optimized build only: it exercises the package, and
# the sanitizer build's server is exercised by the Python client's test.
if(OPPORTUNE_BUILD_TESTS AND NOT OPPORTUNE_SANITIZE)
  find_program(NODE node)
  find_program(NPM npm)
  if(NOT NODE OR NOT NPM)
    message(FATAL_ERROR "node and npm are needed for the TypeScript client's test (scripts/install-deps.sh)")
  endif()
  add_test(NAME typescript_client_test
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tests/package_test.sh ${PROJECT_SOURCE_DIR}
            $<TARGET_FILE:opportune-server>)
  set_tests_properties(typescript_client_test PROPERTIES TIMEOUT 600 LABELS slow)
endif()
