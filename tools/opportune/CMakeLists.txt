add_executable(opportune main.cc plan_commands.cc remote_commands.cc)
target_link_libraries(opportune PRIVATE opportune_core opportune_client CLI11::CLI11)
