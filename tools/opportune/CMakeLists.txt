add_executable(opportune main.cc)
target_link_libraries(opportune PRIVATE opportune_core CLI11::CLI11)
