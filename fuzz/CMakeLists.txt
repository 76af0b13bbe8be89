# One fuzz target per parser and one for whole requests. With OPPORTUNE_FUZZ (clang,
# scripts/fuzz.sh) each links libFuzzer; otherwise each links replay_main.cc and a test
# replays its corpus (fuzz/corpus/NAME), in the optimized and the sanitizer builds.
set(fuzz_core_targets formula preference json_model gridworld prism state)
set(fuzz_targets ${fuzz_core_targets} request)
foreach(name ${fuzz_targets})
  if(OPPORTUNE_FUZZ)
    add_executable(${name}_fuzzer ${name}_fuzzer.cc)
    target_link_options(${name}_fuzzer PRIVATE -fsanitize=fuzzer)
  else()
    add_executable(${name}_fuzzer ${name}_fuzzer.cc replay_main.cc)
    if(OPPORTUNE_BUILD_TESTS)
      add_test(NAME fuzz_corpus_${name}
               COMMAND ${name}_fuzzer ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
    endif()
  endif()
  target_include_directories(${name}_fuzzer PRIVATE ${PROJECT_SOURCE_DIR})
  if(name STREQUAL "request")
    target_link_libraries(${name}_fuzzer PRIVATE opportune_server)
  else()
    target_link_libraries(${name}_fuzzer PRIVATE opportune_core)
  endif()
endforeach()
