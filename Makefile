# CogDrive — two commands on a fresh Debian 12 machine:
#   make demo   installs missing packages, builds, runs the main job on built-in defaults
#   make test   installs missing packages, builds, runs every test
# Also: make build | bench | test-sanitize | fuzz | check-all | format | clean
SHELL := /bin/bash
BUILD ?= build
JOBS ?= $(shell nproc)
SHARED_DATA ?= $(abspath $(CURDIR)/../shared/data)
# Debian 12 packages the project needs (build, tests, benchmarks, later the model/planner/SUMO).
PACKAGES := cmake g++ make pkg-config ccache libgtest-dev libbenchmark-dev \
  nlohmann-json3-dev libcli11-dev libpugixml-dev libproj-dev proj-data libsnappy-dev \
  libzstd-dev zlib1g-dev libcairo2-dev fonts-dejavu-core libeigen3-dev libopenblas-dev \
  coinor-libipopt-dev libtorch-dev libgloo-dev libgif-dev sumo sumo-tools clang libclang-rt-14-dev \
  pybind11-dev python3-dev python3-numpy python3-pytest python3-matplotlib python3-venv
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
CMAKE_FLAGS ?=

.PHONY: deps configure build test test-sanitize bench demo fuzz check-all format clean

deps:
	@missing=$$(for p in $(PACKAGES); do dpkg-query -W -f='$${Status}\n' $$p 2>/dev/null | grep -q 'install ok installed' || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  echo "installing missing Debian packages: $$missing"; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq --no-install-recommends $$missing; \
	fi

$(BUILD)/CMakeCache.txt: | deps
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release -DCOGDRIVE_SHARED_DATA=$(SHARED_DATA) $(CMAKE_FLAGS)

build: deps $(BUILD)/CMakeCache.txt
	cmake --build $(BUILD) -j$(JOBS)

test: build
	cd $(BUILD) && ctest --output-on-failure -j$(JOBS)

test-sanitize: deps
	cmake -S . -B build-sanitize -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCOGDRIVE_SANITIZE=ON \
	  -DCOGDRIVE_BUILD_BENCH=OFF -DCOGDRIVE_WITH_TORCH=OFF -DCOGDRIVE_PYTHON=OFF -DCOGDRIVE_SHARED_DATA=$(SHARED_DATA)
	cmake --build build-sanitize -j$(JOBS)
	cd build-sanitize && ASAN_OPTIONS=detect_leaks=1 LSAN_OPTIONS=suppressions=$(CURDIR)/tests/lsan.supp:print_suppressions=0 ctest --output-on-failure -j$(JOBS)

bench: build
	@tools/run_bench.sh $(BUILD)

fuzz: deps
	@tools/fuzz.sh

check-all:
	@tools/check_all.sh

demo: build
	$(BUILD)/bin/cogdrive demo --out out/demo

format:
	clang-format -i $$(git ls-files '*.cpp' '*.h')

clean:
	rm -rf $(BUILD) build-sanitize build-fuzz
