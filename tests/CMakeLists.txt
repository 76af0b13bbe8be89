include(GoogleTest)

function(opportune_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE opportune_core opportune_test_support
                                         GTest::gtest GTest::gmock GTest::gtest_main)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

add_library(opportune_test_support support/lasso.cc support/random_formula.cc
  support/running_example.cc)
target_include_directories(opportune_test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(opportune_test_support PUBLIC opportune_core)

opportune_test(logic_test logic/parser_test.cc logic/formula_test.cc logic/bad_input_test.cc
  util/bounded_text_test.cc)
opportune_test(automata_test
  automata/bdd_test.cc
  automata/state_count_test.cc
  automata/translate_oracle_test.cc
  automata/export_test.cc
  automata/stepper_test.cc
  automata/limits_test.cc)
add_test(NAME cli_test COMMAND ${CMAKE_COMMAND}
  -DOPPORTUNE=$<TARGET_FILE:opportune> -P ${CMAKE_CURRENT_SOURCE_DIR}/cli/cli_test.cmake)
# The container's runtime packages cover every library the binaries load (sanitizer
# builds load their runtimes too, which no image ships).
if(NOT OPPORTUNE_SANITIZE)
  add_test(NAME dockerfile_runtime_packages COMMAND bash
    ${CMAKE_CURRENT_SOURCE_DIR}/deploy/runtime_packages_test.sh ${PROJECT_SOURCE_DIR}/Dockerfile
    $<TARGET_FILE:opportune-server> $<TARGET_FILE:opportune>)
endif()
target_link_libraries(automata_test PRIVATE nlohmann_json::nlohmann_json)
opportune_test(preferences_test preferences/preference_order_test.cc
  preferences/preference_automaton_test.cc preferences/preference_export_test.cc)
target_link_libraries(preferences_test PRIVATE nlohmann_json::nlohmann_json)
target_compile_definitions(preferences_test PRIVATE OPPORTUNE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
opportune_test(mdp_test mdp/prism_explicit_test.cc mdp/json_format_test.cc mdp/build_stop_test.cc
  mdp/gridworld_test.cc mdp/hostile_input_test.cc)
opportune_test(planning_test planning/qualitative_oracle_test.cc planning/qvbs_test.cc
  planning/product_test.cc planning/improvement_oracle_test.cc
  planning/running_example_test.cc planning/storage_test.cc planning/parallel_solve_test.cc
  planning/decision_targets_test.cc)
target_compile_definitions(planning_test PRIVATE OPPORTUNE_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared"
  OPPORTUNE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Not a test: the search that found examples/cleaning-robot.grid.
add_executable(layout_search support/layout_search.cc)
target_link_libraries(layout_search PRIVATE opportune_test_support)
target_compile_definitions(layout_search PRIVATE OPPORTUNE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The service, through the real server binary on loopback ports.
add_library(opportune_server_test_support server/server_process.cc server/local_cluster.cc)
target_link_libraries(opportune_server_test_support PUBLIC opportune_client opportune_test_support
                      GTest::gtest)
target_compile_definitions(opportune_server_test_support PUBLIC
  OPPORTUNE_SERVER_BINARY="$<TARGET_FILE:opportune-server>"
  OPPORTUNE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(opportune_server_test_support opportune-server)
opportune_test(server_test server/service_test.cc server/bad_input_test.cc
  server/crash_test.cc server/concurrency_test.cc server/tls_test.cc
  server/long_solve_test.cc server/hostile_request_test.cc)
target_link_libraries(server_test PRIVATE opportune_server opportune_server_test_support
                      nlohmann_json::nlohmann_json)
opportune_test(server_parts_test server/store_test.cc server/single_flight_test.cc
  server/batch_commit_test.cc)
opportune_test(redis_store_test server/redis_test.cc)
target_link_libraries(redis_store_test PRIVATE opportune_server opportune_server_test_support)
opportune_test(failover_test server/failover_test.cc)
target_link_libraries(failover_test PRIVATE opportune_server opportune_server_test_support)
opportune_test(cli_remote_test server/cli_remote_test.cc)
target_link_libraries(cli_remote_test PRIVATE opportune_server_test_support)
target_compile_definitions(cli_remote_test PRIVATE OPPORTUNE_CLI_BINARY="$<TARGET_FILE:opportune>")
target_link_libraries(server_parts_test PRIVATE opportune_server opportune_server_test_support)

# Test-only stubs of gRPC's reflection protocol (the server links gRPC's own copy).
set(reflection_proto grpc/reflection/v1alpha/reflection)
set(reflection_dir ${CMAKE_CURRENT_BINARY_DIR}/reflection_proto)
file(MAKE_DIRECTORY ${reflection_dir})
add_custom_command(
  OUTPUT ${reflection_dir}/${reflection_proto}.pb.cc ${reflection_dir}/${reflection_proto}.pb.h
         ${reflection_dir}/${reflection_proto}.grpc.pb.cc
         ${reflection_dir}/${reflection_proto}.grpc.pb.h
  COMMAND protobuf::protoc --proto_path=${CMAKE_CURRENT_SOURCE_DIR}/server/proto
          --cpp_out=${reflection_dir} --grpc_out=${reflection_dir}
          --plugin=protoc-gen-grpc=${GRPC_CPP_PLUGIN} ${reflection_proto}.proto
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/server/proto/${reflection_proto}.proto
  COMMENT "protoc ${reflection_proto}.proto (test stubs)")
add_library(reflection_test_proto STATIC ${reflection_dir}/${reflection_proto}.pb.cc
            ${reflection_dir}/${reflection_proto}.grpc.pb.cc)
target_include_directories(reflection_test_proto SYSTEM PUBLIC ${reflection_dir})
target_compile_options(reflection_test_proto PRIVATE -w)
target_link_libraries(reflection_test_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
opportune_test(configuration_test server/configuration_test.cc)
target_link_libraries(configuration_test PRIVATE opportune_server_test_support
                      reflection_test_proto nlohmann_json::nlohmann_json)
