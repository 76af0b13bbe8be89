# End-to-end checks of the `opportune` command line: exit codes, formats, files, help.
# Run by ctest as `cmake -DOPPORTUNE=<binary> -P cli_test.cmake`.
set(failures 0)

function(expect_run name expected_rc must_contain)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err
                  TIMEOUT 60)
  set(all "${out}${err}")
  if(NOT rc EQUAL expected_rc)
    message(SEND_ERROR "${name}: exit ${rc}, expected ${expected_rc}\n${all}")
    return()
  endif()
  string(FIND "${all}" "${must_contain}" at)
  if(at EQUAL -1)
    message(SEND_ERROR "${name}: output lacks '${must_contain}'\n${all}")
    return()
  endif()
  message(STATUS "ok: ${name}")
endfunction()

expect_run(help 0 "Formula syntax" ${OPPORTUNE} dfa --help)
expect_run(top_help 0 "dfa" ${OPPORTUNE} --help)
expect_run(no_subcommand 1 "subcommand" ${OPPORTUNE})
expect_run(summary 0 "states:       4 (1 accepting, initial 0)" ${OPPORTUNE} dfa "F a & F b")
expect_run(hoa 0 "States: 4" ${OPPORTUNE} dfa "F a & F b" --format hoa)
expect_run(dot 0 "digraph dfa" ${OPPORTUNE} dfa "F a & F b" --format dot)
expect_run(json 0 "\"num_states\":4" ${OPPORTUNE} dfa "F a & F b" --format json)
expect_run(bad_format 1 "--format" ${OPPORTUNE} dfa "F a" --format svg)
expect_run(parse_error 2 "1:6: error: unexpected end of input" ${OPPORTUNE} dfa "F a &")
expect_run(not_co_safe 2 "is not syntactically co-safe" ${OPPORTUNE} dfa "G a")
expect_run(both_inputs 1 "exactly one of FORMULA or --file" ${OPPORTUNE} dfa "F a" --file x)
# Every kind of usage error exits with 1 (CLI11 has a code of its own for each).
expect_run(unknown_option 1 "--no-such-flag" ${OPPORTUNE} dfa "F a" --no-such-flag)
expect_run(missing_value 1 "--format" ${OPPORTUNE} dfa "F a" --format)
expect_run(bad_number 1 "--memory-budget-mb" ${OPPORTUNE} mdp examples/x.grid --memory-budget-mb lots)
expect_run(missing_required 1 "--spec" ${OPPORTUNE} plan examples/x.grid)
expect_run(help_is_success 0 "Usage" ${OPPORTUNE} dfa --help)
# A tiny file for a model far above the budget: refused before it is built.
set(big_grid "${CMAKE_CURRENT_BINARY_DIR}/cli_test_big.grid")
file(WRITE "${big_grid}" "size 4096 4096\nbattery 7\n")
expect_run(over_budget 2 "more than the memory budget of 16 MiB" ${OPPORTUNE} mdp
           "${big_grid}" --memory-budget-mb 16)
# A solve above its budget: refused once the product is built, saying what it takes.
set(wide_grid "${CMAKE_CURRENT_BINARY_DIR}/cli_test_wide.grid")
file(WRITE "${wide_grid}" "size 48 48\nbattery 12\ncost 1\nregion a 20,20\nregion b 28,28\n"
     "region c 20,28\nregion d 28,20\nregion f 24,30\nstart 24,24\n")
expect_run(solve_over_budget 2 "more than the solve budget of 1.0 MiB" ${OPPORTUNE} plan
           "${wide_grid}" --spec "${CMAKE_CURRENT_LIST_DIR}/../../examples/po2.pref"
           --probabilities --solve-memory-mb 1)
expect_run(solve_within_budget 0 "preference nodes" ${OPPORTUNE} plan "${wide_grid}"
           --spec "${CMAKE_CURRENT_LIST_DIR}/../../examples/po2.pref" --probabilities)

set(dir "${CMAKE_CURRENT_BINARY_DIR}/cli_test_tmp")
file(MAKE_DIRECTORY "${dir}")
file(WRITE "${dir}/goal.ltl" "!(b | c)\n  U a\n")
expect_run(from_file 0 "states:       3" ${OPPORTUNE} dfa --file "${dir}/goal.ltl")
file(WRITE "${dir}/bad.ltl" "F a &\n  (b | c\n")
expect_run(file_error_position 2 "2:3: error" ${OPPORTUNE} dfa --file "${dir}/bad.ltl")
expect_run(missing_file 2 "cannot open" ${OPPORTUNE} dfa --file "${dir}/none.ltl")
expect_run(to_file 0 "" ${OPPORTUNE} dfa "F a" --format hoa -o "${dir}/out.hoa")
file(READ "${dir}/out.hoa" written)
string(FIND "${written}" "--END--" at)
if(at EQUAL -1)
  message(SEND_ERROR "to_file: ${dir}/out.hoa lacks --END--")
endif()

# opportune pref
set(examples "${CMAKE_CURRENT_LIST_DIR}/../../examples")
expect_run(pref_help 0 "Specification format" ${OPPORTUNE} pref --help)
expect_run(pref_po1 0 "8 reachable states (7 final), 5 after minimization" ${OPPORTUNE} pref "${examples}/po1.pref")
expect_run(pref_po2 0 "preference graph: 6 nodes" ${OPPORTUNE} pref "${examples}/po2.pref")
expect_run(pref_exchange 0 "16 reachable states (15 final)" ${OPPORTUNE} pref "${examples}/po2.prefscltl")
expect_run(pref_graph 0 "digraph preferences" ${OPPORTUNE} pref "${examples}/po1.pref" --format graph)
expect_run(pref_json 0 "\"states_before_minimization\": 8" ${OPPORTUNE} pref "${examples}/po1.pref" --format json)
file(WRITE "${dir}/cycle.pref" "outcome a = F a\noutcome b = F b\na > b\nb > a\n")
expect_run(pref_cycle 2 "cycle.pref:3:3: error: strict preference has a cycle" ${OPPORTUNE} pref "${dir}/cycle.pref")
expect_run(pref_missing 2 "cannot open" ${OPPORTUNE} pref "${dir}/nothing.pref")

# opportune reach
file(WRITE "${dir}/m.tra" "3 4 6\n0 0 1 0.5 go\n0 0 2 0.5 go\n0 1 0 1 wait\n1 0 1 1\n2 0 0 0.25 back\n2 0 2 0.75 back\n")
file(WRITE "${dir}/m.lab" "0=\"init\" 1=\"goal\"\n0: 0\n1: 1\n")
expect_run(reach_as 0 "Pmax = 1 for goal: 3 states (1 of 1 initial)" ${OPPORTUNE} reach --tra "${dir}/m.tra" --lab "${dir}/m.lab" --target goal --states "${dir}/m.states")
file(READ "${dir}/m.states" states)
if(NOT states STREQUAL "0\n1\n2\n")
  message(SEND_ERROR "reach --states wrote '${states}'")
endif()
expect_run(reach_positive 0 "Pmax > 0 for goal: 3 states" ${OPPORTUNE} reach --tra "${dir}/m.tra" --lab "${dir}/m.lab" --target goal --positive)
expect_run(reach_unknown_label 2 "no label `nope`" ${OPPORTUNE} reach --tra "${dir}/m.tra" --lab "${dir}/m.lab" --target nope)
file(WRITE "${dir}/bad.tra" "3 4 6\n0 0 1 1.5\n")
expect_run(reach_bad_model 2 "bad.tra:2: probability 1.5 is not in (0, 1]" ${OPPORTUNE} reach --tra "${dir}/bad.tra" --lab "${dir}/m.lab" --target goal)

# opportune mdp
expect_run(mdp_summary 0 "transitions:  6" ${OPPORTUNE} mdp "${dir}/m.tra" --lab "${dir}/m.lab")
expect_run(mdp_convert 0 "" ${OPPORTUNE} mdp "${dir}/m.tra" --lab "${dir}/m.lab" --to json -o "${dir}/m.json")
expect_run(mdp_json 0 "choices:      4" ${OPPORTUNE} mdp "${dir}/m.json")
expect_run(reach_json 0 "Pmax = 1 for goal: 3 states" ${OPPORTUNE} reach --model "${dir}/m.json" --target goal)
expect_run(mdp_needs_lab 2 "needs its label file (--lab FILE)" ${OPPORTUNE} mdp "${dir}/m.tra")
file(WRITE "${dir}/bad.json" "{\"initial\": [0], \"states\": [{\"choices\": []}]}")
expect_run(mdp_bad_json 2 "state 0 has no choice" ${OPPORTUNE} mdp "${dir}/bad.json")

# Gridworlds, state files and PRISM output
file(WRITE "${dir}/g.grid" "size 3 2\nbattery 2\nobstacle 1,1\nstochastic 1,0 N E\nregion goal 2,0..1\nstart 0,0\n")
expect_run(mdp_grid 0 "variables:    x, y, battery" ${OPPORTUNE} mdp "${dir}/g.grid")
expect_run(mdp_grid_to_prism 0 "" ${OPPORTUNE} mdp "${dir}/g.grid" --to prism -o "${dir}/g")
expect_run(mdp_prism_with_sta 0 "transitions:  49" ${OPPORTUNE} mdp "${dir}/g.tra" --lab "${dir}/g.lab" --sta "${dir}/g.sta")
expect_run(reach_grid 0 "Pmax = 1 for goal: 9 states (1 of 1 initial)" ${OPPORTUNE} reach --model "${dir}/g.grid" --target goal)
expect_run(mdp_prism_needs_output 2 "give -o BASE" ${OPPORTUNE} mdp "${dir}/g.grid" --to prism)
file(WRITE "${dir}/bad.grid" "size 3 2\nstochastic 1,0 up\n")
expect_run(mdp_bad_grid 2 "bad.grid:2: expected a direction (N, E, S, W) but found `up`" ${OPPORTUNE} mdp "${dir}/bad.grid")
expect_run(mdp_grid_with_lab 2 "label and state files belong to PRISM models only" ${OPPORTUNE} mdp "${dir}/g.grid" --lab "${dir}/g.lab")

# opportune plan / simulate on the running example
set(grid "${CMAKE_CURRENT_LIST_DIR}/../../examples/cleaning-robot.grid")
expect_run(plan_po1 0 "do:          west" ${OPPORTUNE} plan "${grid}" --spec "${examples}/po1.pref" --state x=2,y=1,battery=4)
expect_run(plan_po1_spi 0 "rule:        SPI" ${OPPORTUNE} plan "${grid}" --spec "${examples}/po1.pref" --state 2,1,2 --positive)
expect_run(plan_bad_state 2 "give every state variable" ${OPPORTUNE} plan "${grid}" --spec "${examples}/po1.pref" --state x=2)
expect_run(plan_bad_spec 2 "cannot open" ${OPPORTUNE} plan "${grid}" --spec "${dir}/none.pref")
expect_run(simulate_po2 0 "worsening transitions: 0" ${OPPORTUNE} simulate "${grid}" --spec "${examples}/po2.pref" --state 2,1,4 --episodes 200)
# Quantitative opportunism: p* and p*_W at a state where an improvement is a gamble,
# the max-probability executor's rationale, and three policies side by side.
expect_run(plan_probabilities 0 "p*:          0.500000 (in [0.500000, 0.500000])" ${OPPORTUNE} plan "${grid}" --spec "${examples}/po2.pref" --state x=0,y=0,battery=2 --probabilities)
expect_run(plan_node_probabilities 0 "p*_W:        {B~C} in [0.666666, 0.666667], {D} in [0.166666, 0.166667], {F} in [0.499999, 0.500001]" ${OPPORTUNE} plan "${grid}" --spec "${examples}/po2.pref" --state x=2,y=1,battery=4 --probabilities)
expect_run(plan_max_probability 0 "with probability in [0.500000, 0.500000], the best available" ${OPPORTUNE} plan "${grid}" --spec "${examples}/po2.pref" --state x=0,y=0,battery=2 --opportunism max-probability)
# Bounds are printed outward (down, up), so 1/6 is inside what is shown.
expect_run(plan_sixth_outward 0 "p*:          0.166666 (in [0.166666, 0.166667])" ${OPPORTUNE} plan "${grid}" --spec "${examples}/po1.pref" --state x=4,y=0,battery=3 --probabilities)
expect_run(simulate_p_star_interval 0 "p* in [0.500000, 0.500000]" ${OPPORTUNE} simulate "${grid}" --spec "${examples}/po2.pref" --state x=0,y=0,battery=2 --opportunism max-probability --episodes 10)
# The start cell's label is read: (4,0) is region a.
expect_run(plan_start_satisfied 0 "at (x=4,y=0,battery=3) (satisfied at the start: {A}):" ${OPPORTUNE} plan "${grid}" --spec "${examples}/po1.pref" --state x=4,y=0,battery=3)
expect_run(plan_start_unsatisfied 0 "at (x=2,y=1,battery=4) (nothing satisfied yet):" ${OPPORTUNE} plan "${grid}" --spec "${examples}/po1.pref" --state x=2,y=1,battery=4)
# {B} is reachable from (2,0) with 3 units only through a worsening: no target.
expect_run(plan_targets_without_worsening 0 "improves to: one of [{E}]\n" ${OPPORTUNE} plan "${grid}" --spec "${examples}/po1.pref" --state x=2,y=0,battery=3 --positive)
expect_run(simulate_three_policies 0 "at least one improvement" ${OPPORTUNE} simulate "${grid}" --spec "${examples}/po2.pref" --state x=0,y=0,battery=2 --opportunism max-probability --episodes 500)
expect_run(plan_bad_opportunism 1 "--opportunism: greedy not in" ${OPPORTUNE} plan "${grid}" --spec "${examples}/po2.pref" --opportunism greedy)
expect_run(draw_grid 0 "" ${OPPORTUNE} draw "${grid}" --spec "${examples}/po1.pref" --battery 4 -o "${dir}/po1.svg")
file(READ "${dir}/po1.svg" svg)
if(NOT svg MATCHES "data-cell=\"2,1\" data-action=\"west\" data-rule=\"SASI\"")
  message(SEND_ERROR "draw: (2,1) is not drawn as West / SASI")
endif()
expect_run(draw_bad_battery 2 "battery level 9 is outside 0..4" ${OPPORTUNE} draw "${grid}" --spec "${examples}/po1.pref" --battery 9)

# --version is the project's version (the build passes it in as VERSION).
expect_run(version 0 "opportune ${VERSION}" ${OPPORTUNE} --version)

# --svg starts Graphviz directly: a file name with quotes and $(...) reaches `dot` as one
# argument and runs nothing. A stand-in `dot` on PATH records its arguments.
set(fake_bin "${dir}/fake-bin")
file(MAKE_DIRECTORY "${fake_bin}")
file(WRITE "${fake_bin}/dot" "#!/bin/sh\nprintf '%s\\n' \"$@\" > \"$DOT_ARGS\"\nfor last; do :; done\necho '<svg/>' > \"$last\"\n")
file(CHMOD "${fake_bin}/dot" PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE)
set(svg_dir "${dir}/svg")
file(REMOVE_RECURSE "${svg_dir}")
file(MAKE_DIRECTORY "${svg_dir}")
# A shell would run the touches in the working directory (this script's).
file(REMOVE "${CMAKE_CURRENT_BINARY_DIR}/injected")
set(odd_svg "${svg_dir}/it's \"odd\" $(touch injected) `touch injected`.svg")
expect_run(pref_svg_without_shell 0 "" ${CMAKE_COMMAND} -E env "PATH=${fake_bin}"
  "DOT_ARGS=${svg_dir}/args" ${OPPORTUNE} pref "${examples}/po1.pref" --svg "${odd_svg}")
file(READ "${svg_dir}/args" dot_args)
if(NOT dot_args STREQUAL "-Tsvg\n${odd_svg}.dot\n-o\n${odd_svg}\n")
  message(SEND_ERROR "pref --svg: dot got ${dot_args}")
endif()
if(NOT EXISTS "${odd_svg}" OR EXISTS "${CMAKE_CURRENT_BINARY_DIR}/injected"
   OR EXISTS "${odd_svg}.dot")
  message(SEND_ERROR "pref --svg: wrong files in ${svg_dir}")
endif()
file(MAKE_DIRECTORY "${dir}/empty-bin")
expect_run(pref_svg_without_graphviz 2 "--svg needs Graphviz's `dot`" ${CMAKE_COMMAND} -E env
  "PATH=${dir}/empty-bin" ${OPPORTUNE} pref "${examples}/po1.pref" --svg "${svg_dir}/x.svg")
