# Registers one ctest test per GoogleTest suite of an executable (run after it is
# built): `cmake -DEXE=... -DOUT=... -DLABEL=... -P discover_suites.cmake`. A suite's
# cases run in one process, as the executable runs them, so a fixture's
# SetUpTestSuite (a server, a store) is set up once per suite instead of once per case,
# and a sanitizer build starts a tenth of the processes (docs/benchmarks.md).
execute_process(COMMAND ${EXE} --gtest_list_tests OUTPUT_VARIABLE listing
                RESULT_VARIABLE result TIMEOUT 60)
if(NOT result EQUAL 0)
  message(FATAL_ERROR "${EXE} --gtest_list_tests failed: ${result}")
endif()
string(REPLACE "\n" ";" lines "${listing}")
set(content "")
foreach(line IN LISTS lines)
  # A suite's line is its name and a dot (then, for typed suites, a comment).
  if(line MATCHES "^([^ #][^ ]*)\\.( .*)?$")
    set(suite "${CMAKE_MATCH_1}")
    string(APPEND content
      "add_test([=[${suite}]=] [==[${EXE}]==] [==[--gtest_filter=${suite}.*]==])\n"
      "set_tests_properties([=[${suite}]=] PROPERTIES LABELS ${LABEL})\n")
  endif()
endforeach()
if(content STREQUAL "")
  message(FATAL_ERROR "${EXE} lists no test suites")
endif()
file(WRITE "${OUT}" "${content}")
