# The Python client: stubs generated at build time with Debian's protoc and
# grpc_python_plugin into build/clients/python (with a copy of the package), which is
# what PYTHONPATH needs; the tests run with Debian's /usr/bin/python3 and pytest.
find_program(GRPC_PYTHON_PLUGIN grpc_python_plugin REQUIRED)
set(python_out ${CMAKE_CURRENT_BINARY_DIR})
set(python_stubs ${python_out}/opportune/v1/opportune_pb2.py
    ${python_out}/opportune/v1/opportune_pb2_grpc.py ${python_out}/google/rpc/status_pb2.py)
add_custom_command(
  OUTPUT ${python_stubs}
  COMMAND protobuf::protoc --proto_path=${PROJECT_SOURCE_DIR}/proto
          --python_out=${python_out} --grpc_python_out=${python_out}
          --plugin=protoc-gen-grpc_python=${GRPC_PYTHON_PLUGIN}
          opportune/v1/opportune.proto google/rpc/status.proto
  DEPENDS ${PROJECT_SOURCE_DIR}/proto/opportune/v1/opportune.proto
          ${PROJECT_SOURCE_DIR}/proto/google/rpc/status.proto
  COMMENT "protoc: Python stubs")
file(GLOB python_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/opportune_client/*.py)
set(python_copies)
foreach(source ${python_sources})
  get_filename_component(name ${source} NAME)
  add_custom_command(OUTPUT ${python_out}/opportune_client/${name}
    COMMAND ${CMAKE_COMMAND} -E copy ${source} ${python_out}/opportune_client/${name}
    DEPENDS ${source})
  list(APPEND python_copies ${python_out}/opportune_client/${name})
endforeach()
add_custom_target(python_client ALL DEPENDS ${python_stubs} ${python_copies})

if(OPPORTUNE_BUILD_TESTS)
  add_test(NAME python_client_test
    COMMAND /usr/bin/python3 -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(python_client_test PROPERTIES
    ENVIRONMENT "PYTHONPATH=${python_out};OPPORTUNE_SERVER_BINARY=$<TARGET_FILE:opportune-server>"
    TIMEOUT 300 LABELS slow)
endif()
