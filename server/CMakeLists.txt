# SHA-256 content hashes, shared with the clients (which hash their uploads).
add_library(opportune_content_hash content_hash.cc)
target_include_directories(opportune_content_hash PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(opportune_content_hash PUBLIC absl::strings PRIVATE OpenSSL::Crypto)

# The service library (everything but main), shared by the server and its tests.
add_library(opportune_server
  session_store.cc
  call_context.cc
  store_errors.cc
  memory_budget.cc
  memory_session_store.cc
  sqlite_session_store.cc
  redis_session_store.cc
  metrics.cc
  metrics_http.cc
  tenants.cc
  model_source.cc
  decision_proto.cc
  stored_answer.cc
  undecodable_request.cc
  service_errors.cc
  specification_compiler.cc
  plan_solver.cc
  session_views.cc
  list_pages.cc
  update_sequence.cc
  session_state.cc
  session_registry.cc
  robot_updates.cc
  session_manager.cc
  call_pool.cc
  action_streams.cc
  planner_service.cc
)
target_link_libraries(opportune_server
  PUBLIC opportune_core opportune_proto opportune_content_hash gRPC::grpc++ spdlog::spdlog
  PRIVATE SQLite::SQLite3 PkgConfig::hiredis)
target_compile_definitions(opportune_server PUBLIC OPPORTUNE_VERSION="${PROJECT_VERSION}")
# One unit per eight files: gRPC's and protobuf's headers parsed once, not fourteen times.
set_target_properties(opportune_server PROPERTIES UNITY_BUILD ${OPPORTUNE_UNITY_BUILD}
                      UNITY_BUILD_BATCH_SIZE 8)
opportune_glue(opportune_server)

add_executable(opportune-server server_main.cc)
target_link_libraries(opportune-server PRIVATE opportune_server CLI11::CLI11
                      gRPC::grpc++_reflection)
opportune_glue(opportune-server)
