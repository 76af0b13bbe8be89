# The TypeScript client's tests: compiled with the package's own TypeScript into the
# build folder (two builds never share output), run with Node's test runner against the
# real server. `npm ci` (scripts/install-deps.sh) provides node_modules.
if(OPPORTUNE_BUILD_TESTS)
  find_program(NODE node)
  find_program(NPX npx)
  if(NODE AND NPX)
    set(ts_out ${CMAKE_CURRENT_BINARY_DIR}/dist)
    add_test(NAME typescript_client_test
      COMMAND sh -c "${NPX} --no-install tsc -p . --outDir ${ts_out} && ${NODE} --test ${ts_out}/test/"
      WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
    set_tests_properties(typescript_client_test PROPERTIES
      ENVIRONMENT "NODE_PATH=${CMAKE_CURRENT_SOURCE_DIR}/node_modules;OPPORTUNE_PROTO_DIR=${PROJECT_SOURCE_DIR}/proto;OPPORTUNE_EXAMPLES_DIR=${PROJECT_SOURCE_DIR}/examples;OPPORTUNE_SERVER_BINARY=$<TARGET_FILE:opportune-server>"
      TIMEOUT 300 LABELS slow)
  else()
    message(WARNING "node/npx not found: the TypeScript client's tests are not run")
  endif()
endif()
