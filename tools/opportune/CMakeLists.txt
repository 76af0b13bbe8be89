add_executable(opportune main.cc plan_commands.cc)
    target_link_libraries(opportune PRIVATE opportune_core CLI11::CLI11)
