# A test executable: `opportune_test(NAME LABEL label LIBRARIES libs... SOURCES files...)`.
# LABEL is what `ctest -L` selects: unit (in-process, seconds), integration (starts
# servers, stores, proxies or the CLI), slow (whole client packages). Its files compile as
# one unit (GoogleTest's and gRPC's headers are parsed once per executable, not once per
# file: a quarter of the compile time), at -O1 in the optimized build and the sanitizer
# build's -O0 (the code under test keeps its own flags: -O1 there for the solver).
function(opportune_test name)
  cmake_parse_arguments(arg "" "LABEL" "LIBRARIES;SOURCES" ${ARGN})
  add_executable(${name} ${arg_SOURCES})
  target_link_libraries(${name} PRIVATE ${arg_LIBRARIES} opportune_test_support
                                         GTest::gtest GTest::gmock GTest::gtest_main)
  if(NOT OPPORTUNE_SANITIZE)
    target_compile_options(${name} PRIVATE -O1)
  endif()
  set_target_properties(${name} PROPERTIES UNITY_BUILD ${OPPORTUNE_UNITY_BUILD}
                                           UNITY_BUILD_BATCH_SIZE 16)
  # One ctest test per suite (tests/cmake/discover_suites.cmake), listed after each build.
  set(suites ${CMAKE_CURRENT_BINARY_DIR}/${name}_suites.cmake)
  add_custom_command(TARGET ${name} POST_BUILD
    COMMAND ${CMAKE_COMMAND} -DEXE=$<TARGET_FILE:${name}> -DOUT=${suites}
            -DLABEL=${arg_LABEL} -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/discover_suites.cmake
    BYPRODUCTS ${suites} VERBATIM)
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${suites})
endfunction()

add_library(opportune_test_support support/lasso.cc support/random_formula.cc support/examples.cc
  support/running_example.cc)
target_include_directories(opportune_test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(opportune_test_support PUBLIC opportune_core)
target_compile_definitions(opportune_test_support PRIVATE OPPORTUNE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
opportune_compute_bound(opportune_test_support)
set_target_properties(opportune_test_support PROPERTIES UNITY_BUILD ${OPPORTUNE_UNITY_BUILD})

opportune_test(logic_test LABEL unit LIBRARIES opportune_logic opportune_automata opportune_util
  SOURCES logic/parser_test.cc logic/formula_test.cc logic/bad_input_test.cc
          util/bounded_text_test.cc)
opportune_test(automata_test LABEL unit
  LIBRARIES opportune_automata opportune_util nlohmann_json::nlohmann_json
  SOURCES automata/bdd_test.cc automata/state_count_test.cc automata/translate_oracle_test.cc
          automata/export_test.cc automata/stepper_test.cc automata/limits_test.cc)
opportune_test(preferences_test LABEL unit
  LIBRARIES opportune_preferences nlohmann_json::nlohmann_json
  SOURCES preferences/preference_order_test.cc preferences/preference_automaton_test.cc
          preferences/preference_export_test.cc)
opportune_test(mdp_test LABEL unit LIBRARIES opportune_mdp opportune_util
  SOURCES mdp/prism_explicit_test.cc mdp/json_format_test.cc mdp/build_stop_test.cc
          mdp/gridworld_test.cc mdp/hostile_input_test.cc mdp/sampling_test.cc)
opportune_test(planning_test LABEL unit LIBRARIES opportune_planning
  SOURCES planning/qualitative_oracle_test.cc planning/qvbs_test.cc planning/product_test.cc
          planning/improvement_oracle_test.cc planning/running_example_test.cc
          planning/storage_test.cc planning/parallel_solve_test.cc
          planning/decision_targets_test.cc planning/solve_memory_test.cc)
target_compile_definitions(planning_test PRIVATE OPPORTUNE_QVBS_DIR="${PROJECT_SOURCE_DIR}/tests/data/qvbs"
  OPPORTUNE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# Its oracles and stress tests loop in the test files themselves (three times slower
# at the sanitizer build's -O0).
opportune_compute_bound(planning_test)
# The quantitative solver against exact rationals (GMP: Debian's libgmp-dev, the
# standard multiprecision library; a rational linear solver by hand would be the
# oracle's own risk).
add_library(opportune_exact_oracle support/exact_reachability.cc)
target_include_directories(opportune_exact_oracle PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(opportune_exact_oracle PUBLIC gmpxx gmp)
opportune_compute_bound(opportune_exact_oracle)
opportune_test(quantitative_test LABEL unit LIBRARIES opportune_planning opportune_exact_oracle
  SOURCES planning/max_reachability_test.cc planning/improvement_probability_test.cc
          planning/sound_reachability_test.cc)
opportune_compute_bound(quantitative_test)
# What is printed of the certified bounds (rounded outward), and what decisions say,
# against exact rationals.
opportune_test(printing_test LABEL unit LIBRARIES opportune_planning opportune_exact_oracle
  SOURCES util/outward_decimal_test.cc planning/printed_bounds_test.cc)

add_test(NAME cli_test COMMAND ${CMAKE_COMMAND}
  -DOPPORTUNE=$<TARGET_FILE:opportune> -DVERSION=${PROJECT_VERSION}
  -P ${CMAKE_CURRENT_SOURCE_DIR}/cli/cli_test.cmake)
set_tests_properties(cli_test PROPERTIES LABELS integration)
# Every bound `opportune plan` prints contains the exact value (read as exact decimals).
add_test(NAME cli_printed_bounds COMMAND ${Python3_EXECUTABLE}
  ${CMAKE_CURRENT_SOURCE_DIR}/cli/printed_bounds_test.py $<TARGET_FILE:opportune>
  ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_printed_bounds PROPERTIES LABELS integration)
# The demo, redirected as `make demo > log 2>&1` would: nothing of it is lost.
add_test(NAME demo_output_survives_redirection COMMAND bash
  ${CMAKE_CURRENT_SOURCE_DIR}/cli/demo_test.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR})
set_tests_properties(demo_output_survives_redirection PROPERTIES LABELS integration TIMEOUT 300)
# The container's runtime packages cover every library the binaries load (sanitizer
# builds load their runtimes too, which no image ships).
if(NOT OPPORTUNE_SANITIZE)
  add_test(NAME dockerfile_runtime_packages COMMAND bash
    ${CMAKE_CURRENT_SOURCE_DIR}/deploy/runtime_packages_test.sh ${PROJECT_SOURCE_DIR}/Dockerfile
    $<TARGET_FILE:opportune-server> $<TARGET_FILE:opportune>)
  set_tests_properties(dockerfile_runtime_packages PROPERTIES LABELS unit)
  # The image and the compose stack built and run with podman (its own time, about
  # three minutes, most of it building the image; alone, so it measures like an
  # operator's build). container_client_test is its host side, run phase by phase.
  # Built by the container test itself (its first step, a fixture), so that its
  # compile counts in its own time, not in the other tests' build.
  add_executable(container_client_test EXCLUDE_FROM_ALL deploy/container_client_test.cc)
  target_link_libraries(container_client_test PRIVATE opportune_server_test_support
                        GTest::gtest GTest::gtest_main)
  add_test(NAME container_client_build COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR}
           --target container_client_test)
  set_tests_properties(container_client_build PROPERTIES LABELS "slow;container"
                       FIXTURES_SETUP container_client RUN_SERIAL TRUE)
  add_test(NAME container_test COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/deploy/container_test.sh
           ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR})
  set_tests_properties(container_test PROPERTIES LABELS "slow;container" TIMEOUT 2700
                       RUN_SERIAL TRUE FIXTURES_REQUIRED container_client)
  # examples/cleaning-robot.json (shipped with the clients, whose fleet examples move
  # robots by it) is the conversion of examples/cleaning-robot.grid, not a copy that
  # can drift.
  add_test(NAME example_json_model_is_the_gridworld COMMAND sh -c
    "$<TARGET_FILE:opportune> mdp --to json ${PROJECT_SOURCE_DIR}/examples/cleaning-robot.grid | cmp - ${PROJECT_SOURCE_DIR}/examples/cleaning-robot.json")
  set_tests_properties(example_json_model_is_the_gridworld PROPERTIES LABELS unit)
  # The Kubernetes manifests against the API's schemas, offline (deploy/k8s-validate).
  add_test(NAME k8s_manifests COMMAND bash
           ${CMAKE_CURRENT_SOURCE_DIR}/deploy/k8s_manifests_test.sh ${PROJECT_SOURCE_DIR})
  set_tests_properties(k8s_manifests PROPERTIES LABELS unit)
endif()
# The build's include check refuses an include its dependency lists do not allow.
add_test(NAME layering_check_refuses_wrong_includes
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/build/layering_test.sh ${PROJECT_SOURCE_DIR}
          ${Python3_EXECUTABLE} ${OPPORTUNE_LAYERING_ARGS})
set_tests_properties(layering_check_refuses_wrong_includes PROPERTIES LABELS unit)

# Not a test: the search that found examples/cleaning-robot.grid.
# Built on request (`cmake --build build --target layout_search`) in sanitizer builds.
if(OPPORTUNE_SANITIZE)
  add_executable(layout_search EXCLUDE_FROM_ALL support/layout_search.cc)
else()
  add_executable(layout_search support/layout_search.cc)
endif()
target_link_libraries(layout_search PRIVATE opportune_test_support)
target_compile_definitions(layout_search PRIVATE OPPORTUNE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The service, through the real server binary on loopback ports.
add_library(opportune_server_test_support server/server_process.cc server/local_cluster.cc
  server/fleet_driver.cc server/fault_fleet.cc server/durable_redis.cc)
target_link_libraries(opportune_server_test_support PUBLIC opportune_server opportune_client opportune_test_support
                      GTest::gtest)
target_compile_definitions(opportune_server_test_support PUBLIC
  OPPORTUNE_SERVER_BINARY="$<TARGET_FILE:opportune-server>"
  OPPORTUNE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(opportune_server_test_support opportune-server)
set_target_properties(opportune_server_test_support PROPERTIES
                      UNITY_BUILD ${OPPORTUNE_UNITY_BUILD})
if(NOT OPPORTUNE_SANITIZE)
  target_compile_options(opportune_server_test_support PRIVATE -O1)  # as the tests
endif()
# The service's integration tests, one executable (and one unit: gRPC's and GoogleTest's
# headers parsed once; each executable of its own cost a dozen seconds of compile and a
# link in each build).
opportune_test(server_test LABEL integration
  LIBRARIES opportune_server opportune_server_test_support reflection_test_proto
            nlohmann_json::nlohmann_json
  SOURCES server/service_test.cc server/bad_input_test.cc server/crash_test.cc
          server/concurrency_test.cc server/tls_test.cc server/long_solve_test.cc
          server/hostile_request_test.cc server/probabilities_service_test.cc
          server/redis_test.cc server/failover_test.cc server/cli_remote_test.cc
          server/configuration_test.cc server/pagination_test.cc
          server/redis_fault_test.cc server/memory_limit_test.cc
          server/stream_limits_test.cc server/call_queue_test.cc
          server/thread_limit_test.cc)
target_compile_definitions(server_test PRIVATE OPPORTUNE_CLI_BINARY="$<TARGET_FILE:opportune>")
add_dependencies(server_test opportune)
opportune_test(server_parts_test LABEL unit
  LIBRARIES opportune_server opportune_server_test_support
  SOURCES server/store_test.cc server/single_flight_test.cc server/batch_commit_test.cc
          server/session_parts_test.cc server/robot_updates_test.cc
          server/proto_compatibility_test.cc server/store_faults_test.cc
          server/list_pages_test.cc server/call_pool_test.cc)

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
