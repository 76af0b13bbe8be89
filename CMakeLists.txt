cmake_minimum_required(VERSION 3.25)
project(opportune VERSION 0.1.0 LANGUAGES CXX)

# C++20; Debian's Abseil 20220623 pins its own string_view/optional (ABSL_OPTION_USE_STD_*
# = 0), so its ABI does not depend on our language level.
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

option(OPPORTUNE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(OPPORTUNE_BUILD_TESTS "Build the tests" ON)
option(OPPORTUNE_BUILD_BENCH "Build the benchmarks" ON)
# Unity builds (several files compiled as one unit) halve the compile time; clang-tidy
# needs one compile command per file, so `make lint` configures its build without.
option(OPPORTUNE_UNITY_BUILD "Compile tests, the server library and the CLI as units" ON)
# Coverage-guided fuzzing (scripts/fuzz.sh): clang with libFuzzer, ASan and UBSan.
option(OPPORTUNE_FUZZ "Build the fuzz targets with libFuzzer (clang only)" OFF)

if(OPPORTUNE_FUZZ)
  # clang's warnings differ from GCC's, which the code is kept clean for.
  add_compile_options(-Wall -fsanitize=fuzzer-no-link,address,undefined
                      -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
  add_compile_definitions(OPPORTUNE_SANITIZE=1)
else()
  add_compile_options(-Wall -Wextra -Wpedantic -Wold-style-cast -Werror)
endif()
# x86-64-v2 (every x86-64 server CPU since 2009): std::popcount becomes one
# instruction instead of a library call. The product build and every bit-set count
# use it.
option(OPPORTUNE_X86_64_V2 "Target x86-64-v2 (POPCNT, SSE4.2) on x86-64" ON)
if(OPPORTUNE_X86_64_V2 AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  add_compile_options(-march=x86-64-v2)
endif()
# GNU gold (binutils, next to the default linker) links the test executables, the
# server and the CLI in a quarter of ld.bfd's time (server_test: 1.8 s -> 0.5 s).
include(CheckLinkerFlag)
check_linker_flag(CXX "-fuse-ld=gold" OPPORTUNE_HAS_GOLD)
if(OPPORTUNE_HAS_GOLD AND NOT OPPORTUNE_FUZZ)
  add_link_options(-fuse-ld=gold)
endif()
if(OPPORTUNE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
  add_compile_definitions(OPPORTUNE_SANITIZE=1)
endif()

# How fast the tests run against how fast they build (docs/benchmarks.md, "the test
# loop"). The sanitizer build compiles at the build type's level (the Makefile asks for
# -O0: ASan and UBSan at -O2 take five times as long to compile); the solver and the
# tests' oracles (tests/support) get -O1 there so the tests still run in seconds.
# Everything else keeps the build type's flags (-O3 in Release: what ships).
function(opportune_compute_bound target)
  if(OPPORTUNE_SANITIZE)
    target_compile_options(${target} PRIVATE -O1)
  endif()
endfunction()
# The service's, the CLI's and the wire's code only passes requests to the solver and to
# gRPC and protobuf (Debian's, at -O2): -O2 instead of -O3 in Release, a sixth less to
# compile (server_main.cc: 22 s -> 19 s) at no cost the service benchmarks can see.
function(opportune_glue target)
  if(CMAKE_BUILD_TYPE STREQUAL "Release")
    target_compile_options(${target} PRIVATE -O2)
  endif()
endfunction()

find_package(absl REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
find_package(LibLZMA REQUIRED)
# The service: gRPC and protobuf from Debian (protobuf has no CMake config; gRPC's
# needs protobuf-compiler-grpc), spdlog for logs, SQLite for the session store,
# OpenSSL's libcrypto for SHA-256 content hashes (gRPC links it already).
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(spdlog REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(hiredis REQUIRED IMPORTED_TARGET hiredis)
find_package(OpenSSL REQUIRED)
find_program(GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)

if(OPPORTUNE_BUILD_TESTS)
  enable_testing()  # before the folders that add tests (clients/python)
endif()
add_subdirectory(core)
# Every build checks the include graph: core's stages against their dependency lists
# (core/CMakeLists.txt), core against the service, the tests against the benchmarks.
find_package(Python3 REQUIRED COMPONENTS Interpreter)
file(GLOB_RECURSE layered_files CONFIGURE_DEPENDS
     ${PROJECT_SOURCE_DIR}/core/*.h ${PROJECT_SOURCE_DIR}/core/*.cc
     ${PROJECT_SOURCE_DIR}/server/*.h ${PROJECT_SOURCE_DIR}/server/*.cc
     ${PROJECT_SOURCE_DIR}/tests/*.h ${PROJECT_SOURCE_DIR}/tests/*.cc)
set(layering_stamp ${CMAKE_CURRENT_BINARY_DIR}/layering.stamp)
add_custom_command(OUTPUT ${layering_stamp}
  COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check_layering.py
          --root=${PROJECT_SOURCE_DIR} ${OPPORTUNE_LAYERING_ARGS}
          --forbid=core:server,proto,clients,tools,tests,bench,fuzz,grpc,grpcpp,google,opportune
          --forbid=server:tools,tests,bench,fuzz
          --forbid=tests:bench
  COMMAND ${CMAKE_COMMAND} -E touch ${layering_stamp}
  DEPENDS ${layered_files} ${PROJECT_SOURCE_DIR}/scripts/check_layering.py
  COMMENT "Checking the include graph against the libraries' dependencies")
add_custom_target(layering ALL DEPENDS ${layering_stamp})
add_subdirectory(proto)
add_subdirectory(server)
add_subdirectory(clients/cpp)
add_subdirectory(clients/python)
add_subdirectory(clients/typescript)
add_subdirectory(tools/opportune)
add_subdirectory(fuzz)

if(OPPORTUNE_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
  add_subdirectory(tests)
endif()
if(OPPORTUNE_BUILD_BENCH AND NOT OPPORTUNE_SANITIZE)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
