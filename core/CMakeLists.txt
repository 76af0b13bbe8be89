# The solver library: no gRPC, no protobuf, no I/O threads.
add_library(opportune_core
  logic/formula.cc
  logic/formula_error.cc
  logic/parser.cc
  logic/scltl.cc
  logic/implication.cc
  automata/bdd.cc
  automata/label.cc
  automata/dfa.cc
  automata/dfa_stepper.cc
  automata/translate.cc
  automata/minimize.cc
  automata/hoa_export.cc
  automata/dot_export.cc
  automata/json_export.cc
  preferences/specification.cc
  preferences/preference_order.cc
  preferences/preference_automaton.cc
  preferences/preference_export.cc
  mdp/mdp.cc
  mdp/line_reader.cc
  mdp/prism_explicit.cc
  mdp/json_format.cc
  mdp/gridworld.cc
  mdp/model_files.cc
  util/text_file.cc
  util/bounded_text.cc
  util/huge_page_allocator.cc
  planning/qualitative.cc
  planning/product.cc
  planning/node_regions.cc
  planning/improvement.cc
  planning/plan.cc
  planning/executor.cc
  planning/simulation.cc
  planning/gridworld_picture.cc
)
target_include_directories(opportune_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(opportune_core
  PUBLIC absl::status absl::statusor absl::strings absl::str_format absl::cord
         absl::flat_hash_map absl::hash absl::span absl::synchronization absl::time
  PRIVATE nlohmann_json::nlohmann_json LibLZMA::LibLZMA)
