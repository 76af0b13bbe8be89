# The two commands a new user needs: `make demo` and `make test`.
# Both install what is missing (Debian 12 packages), build, and run.
.PHONY: all deps deps-debian deps-npm build build-server build-asan test test-release test-asan test-container format-check demo bench fuzz lint clean

JOBS ?= $(shell nproc)
CMAKE_FLAGS ?=

all: build

deps:
	@bash scripts/install-deps.sh

# The two halves of deps: Debian's packages (what the builds need), then npm's (the
# TypeScript client's and the manifests' tests), which can install while builds compile.
deps-debian:
	@bash scripts/install-deps.sh --no-npm
deps-npm: deps-debian
	@bash scripts/install-deps.sh --npm-only

build: deps-debian
	@cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_EXPORT_COMPILE_COMMANDS=ON $(CMAKE_FLAGS) >/dev/null
	@cmake --build build -j $(JOBS)

# Only the two binaries a server image ships (the Dockerfile's build stage): no tests,
# benchmarks or fuzzers.
build-server:
	@cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DOPPORTUNE_BUILD_TESTS=OFF \
	  -DOPPORTUNE_BUILD_BENCH=OFF $(CMAKE_FLAGS) >/dev/null
	@cmake --build build --target opportune-server opportune -j $(JOBS)

# AddressSanitizer + UndefinedBehaviorSanitizer build of the same sources, with
# assertions, at -O0 with line tables (the solver and its oracle tests at -O1: see
# opportune_compute_bound in CMakeLists.txt).
build-asan: deps-debian
	@cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG=-g1 \
	  -DOPPORTUNE_SANITIZE=ON $(CMAKE_FLAGS) >/dev/null
	@cmake --build build-asan -j $(JOBS)

format-check: deps-debian
	@files=$$(git ls-files '*.h' '*.cc'); \
	 if [ -n "$$files" ]; then clang-format --dry-run -Werror $$files; fi
	@echo "format-check: clean"

# The optimized build's tests but the container test (test-container).
test-release: build deps-npm
	@cd build && ctest --output-on-failure -j $(JOBS) -LE container

test-asan: build-asan
	@cd build-asan && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 \
	  UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 ctest --output-on-failure -j $(JOBS)

# The image and the compose stack (podman; tests/deploy/container_test.sh).
test-container: build
	@cd build && ctest --output-on-failure -L container

# Every test, in the optimized build and again under ASan+UBSan, then the container
# test alone. The optimized build's tests mostly wait (servers, sockets, child
# processes), so they run while the sanitizer build compiles: a core they leave idle
# compiles instead (docs/benchmarks.md, "The test loop"); npm's packages install
# meanwhile too. Each phase prints when it ends.
test: format-check
	@$(MAKE) --no-print-directory -j3 test-release build-asan
	@echo "make test: both builds and the optimized build's tests done at $$(date +%T)"
	@$(MAKE) --no-print-directory test-asan
	@echo "make test: the sanitizer build's tests done at $$(date +%T)"
	@$(MAKE) --no-print-directory test-container
	@echo "make test: the container test done at $$(date +%T)"

demo: build
	@bash scripts/install-deps.sh --demo
	@bash scripts/demo.sh build

bench: build
	@cmake --build build --target benchmarks -j $(JOBS)
	@bash scripts/bench.sh build

# Coverage-guided fuzzing with libFuzzer (clang 14, ASan+UBSan) of every parser and of
# whole requests, FUZZ_SECONDS per target (default 60), FUZZ_JOBS at a time.
fuzz: deps
	@bash scripts/fuzz.sh

# clang-tidy over the library and tools (checks: .clang-tidy); fails on any warning.
# Its own configuration without unity builds (one compile command per file), with the
# generated protobuf headers.
lint: deps-debian
	@cmake -S . -B build-lint -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_EXPORT_COMPILE_COMMANDS=ON \
	  -DOPPORTUNE_UNITY_BUILD=OFF -DOPPORTUNE_BUILD_TESTS=OFF >/dev/null
	@cmake --build build-lint --target opportune_proto -j $(JOBS) >/dev/null
	@out=$$(for f in $$(git ls-files 'core/*.cc' 'tools/*.cc' 'server/*.cc' 'clients/cpp/*.cc' 'proto/*.cc'); do \
	  clang-tidy -p build-lint --quiet "$$f" 2>/dev/null; done | grep -E 'warning:|error:'); \
	 if [ -n "$$out" ]; then echo "$$out"; exit 1; fi; echo "clang-tidy: clean"

clean:
	rm -rf build build-asan build-fuzz build-lint
