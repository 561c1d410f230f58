# The two quick-start commands (`make run`, `make test`) and a few helpers.
# Every target runs the set-up first, so a fresh Debian machine needs nothing else.
BUILD ?= build
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?=

.PHONY: all setup build run test test-core bench fuzz install-test format clean

all: build

setup:
	@scripts/setup.sh

$(BUILD)/CMakeCache.txt:
	@scripts/setup.sh
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release $(CMAKE_FLAGS)

build: setup $(BUILD)/CMakeCache.txt
	cmake --build $(BUILD) -j $(JOBS)

## The main job: the paper's experiment on the shipped robot scenario, on the mission
## simulator and on physics (docs/paper.md, docs/testbed.md).
run: build
	$(BUILD)/tools/musel paper --engine enki --out out/paper

## Every test, through ctest (the include layering and the Python module's pytest suites,
## python_*, among them); then the toolkit alone.
test: build
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS) --timeout 600
	$(MAKE) --no-print-directory test-core

## The toolkit without the robot (MUSEL_BUILD_ROBOT=OFF: no Enki, no gnuplot) and without the
## PETSc engines (MUSEL_WITH_PETSC=OFF: their not-built errors are tested there): its build,
## its tests and the find_package consumer (docs/architecture.md).
test-core: setup
	cmake -S . -B $(BUILD)-core -DCMAKE_BUILD_TYPE=Release -DMUSEL_BUILD_ROBOT=OFF -DMUSEL_WITH_PETSC=OFF $(CMAKE_FLAGS)
	cmake --build $(BUILD)-core -j $(JOBS)
	cd $(BUILD)-core && ctest --output-on-failure -j $(JOBS) --timeout 600

## Benchmarks (not part of `make test`); results are recorded in bench/README.md.
bench: setup
	cmake -S . -B build-bench -DCMAKE_BUILD_TYPE=Release -DMUSEL_BUILD_BENCH=ON -DMUSEL_BUILD_TESTS=OFF
	cmake --build build-bench -j $(JOBS)

## libFuzzer targets (clang); see fuzz/README.md for how long to run them.
fuzz:
	@scripts/setup.sh --fuzz
	CXX=clang++ cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMUSEL_BUILD_FUZZ=ON \
	  -DMUSEL_BUILD_TESTS=OFF -DMUSEL_BUILD_TOOLS=OFF
	cmake --build build-fuzz -j $(JOBS)

format:
	clang-format -i $$(git ls-files '*.cpp' '*.hpp')

clean:
	rm -rf $(BUILD) $(BUILD)-core build-bench build-fuzz
