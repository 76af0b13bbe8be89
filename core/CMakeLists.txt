# The solver: one library per stage of the pipeline (docs/architecture.md), no gRPC, no
# protobuf, no I/O threads. Each stage names the stages its headers include as PUBLIC
# and those only its sources include as PRIVATE; the layering check below fails the
# build when an #include disagrees with these lists.
set(absl_basics absl::status absl::statusor absl::strings absl::str_format)

add_library(opportune_util
  util/text_file.cc
  util/bounded_text.cc
  util/outward_decimal.cc
  util/huge_page_allocator.cc)
target_link_libraries(opportune_util PUBLIC ${absl_basics})

add_library(opportune_logic
  logic/formula.cc
  logic/formula_error.cc
  logic/parser.cc
  logic/scltl.cc
  logic/implication.cc)
target_link_libraries(opportune_logic PUBLIC ${absl_basics} absl::flat_hash_map absl::span
                      PRIVATE opportune_util)

add_library(opportune_automata
  automata/bdd.cc
  automata/label.cc
  automata/dfa.cc
  automata/dfa_stepper.cc
  automata/translate.cc
  automata/minimize.cc
  automata/hoa_export.cc
  automata/dot_export.cc
  automata/json_export.cc)
target_link_libraries(opportune_automata
  PUBLIC opportune_logic absl::flat_hash_map absl::span
  PRIVATE opportune_util absl::synchronization absl::time)

add_library(opportune_preferences
  preferences/specification.cc
  preferences/preference_order.cc
  preferences/preference_automaton.cc
  preferences/preference_export.cc)
target_link_libraries(opportune_preferences
  PUBLIC opportune_automata
  PRIVATE opportune_logic opportune_util nlohmann_json::nlohmann_json absl::synchronization)

add_library(opportune_mdp
  mdp/mdp.cc
  mdp/line_reader.cc
  mdp/prism_explicit.cc
  mdp/json_format.cc
  mdp/gridworld.cc
  mdp/model_files.cc)
target_link_libraries(opportune_mdp
  PUBLIC opportune_util absl::flat_hash_map absl::span absl::cord
  PRIVATE nlohmann_json::nlohmann_json LibLZMA::LibLZMA)

add_library(opportune_planning
  planning/qualitative.cc
  planning/build_product.cc
  planning/product_build/label_table.cc
  planning/product_build/step_table.cc
  planning/product_build/state_owners.cc
  planning/product_build/reachability_sweep.cc
  planning/product_build/pair_numbering.cc
  planning/product_build/product_arrays.cc
  planning/node_regions.cc
  planning/improvement.cc
  planning/strongly_connected_components.cc
  planning/max_reachability.cc
  planning/improvement_probability.cc
  planning/solve_memory.cc
  planning/plan.cc
  planning/executor.cc
  planning/simulation.cc
  planning/gridworld_picture.cc)
target_link_libraries(opportune_planning
  PUBLIC opportune_automata opportune_mdp opportune_preferences opportune_util
         absl::flat_hash_map absl::hash absl::synchronization absl::time)

set(OPPORTUNE_CORE_STAGES util logic automata preferences mdp planning)
foreach(stage ${OPPORTUNE_CORE_STAGES})
  target_include_directories(opportune_${stage} PUBLIC ${PROJECT_SOURCE_DIR})
  opportune_compute_bound(opportune_${stage})
  # The sanitizer build compiles each stage as one unit (its Abseil headers parsed once);
  # the optimized build in units of four files, so that one changed file rebuilds with
  # three others (README, "The inner loop").
  if(OPPORTUNE_SANITIZE)
    set_target_properties(opportune_${stage} PROPERTIES UNITY_BUILD ${OPPORTUNE_UNITY_BUILD})
  else()
    set_target_properties(opportune_${stage} PROPERTIES UNITY_BUILD ${OPPORTUNE_UNITY_BUILD}
                                                        UNITY_BUILD_BATCH_SIZE 4)
  endif()
endforeach()

# The whole solver, for the server, the tools and the tests of several stages.
add_library(opportune_core INTERFACE)
target_link_libraries(opportune_core INTERFACE opportune_planning)

# What the layering check (top-level CMakeLists.txt) holds the includes to.
set(layering_args)
foreach(stage ${OPPORTUNE_CORE_STAGES})
  get_target_property(all_deps opportune_${stage} LINK_LIBRARIES)
  get_target_property(public_deps opportune_${stage} INTERFACE_LINK_LIBRARIES)
  set(public_stages)
  set(private_stages)
  foreach(dep ${all_deps})
    if(dep MATCHES "^opportune_(.*)$")
      if(dep IN_LIST public_deps)
        list(APPEND public_stages ${CMAKE_MATCH_1})
      else()
        list(APPEND private_stages ${CMAKE_MATCH_1})
      endif()
    endif()
  endforeach()
  string(REPLACE ";" "," public_stages "${public_stages}")
  string(REPLACE ";" "," private_stages "${private_stages}")
  list(APPEND layering_args "--stage=${stage}:${public_stages}:${private_stages}")
endforeach()
set(OPPORTUNE_LAYERING_ARGS ${layering_args} PARENT_SCOPE)
