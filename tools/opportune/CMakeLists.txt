# One file per subcommand (its options and what it runs); main.cc registers them.
add_executable(opportune main.cc dfa_command.cc pref_command.cc mdp_command.cc reach_command.cc
  plan_commands.cc graphviz.cc remote_common.cc session_command.cc robot_command.cc
  act_command.cc fleet_command.cc export_command.cc status_command.cc health_command.cc)
target_compile_definitions(opportune PRIVATE OPPORTUNE_VERSION="${PROJECT_VERSION}")
target_link_libraries(opportune PRIVATE opportune_core opportune_client CLI11::CLI11)
# One unit: CLI11 and gRPC headers are parsed and instantiated once, not once per file.
set_target_properties(opportune PROPERTIES UNITY_BUILD ${OPPORTUNE_UNITY_BUILD}
                      UNITY_BUILD_BATCH_SIZE 0)
opportune_glue(opportune)
