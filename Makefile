# sylva: the two README commands are `make demo` (main job) and `make test` (every test).
BUILD ?= build
JOBS ?= 2
PYTHON ?= /usr/bin/python3
OUT ?= out/demo
CMAKE_ARGS ?=

.PHONY: deps configure build test demo bench eval docs install-venv clean

deps:
	@bash scripts/install-deps.sh

$(BUILD)/CMakeCache.txt:
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release -DPython_EXECUTABLE=$(PYTHON) $(CMAKE_ARGS)

configure: deps $(BUILD)/CMakeCache.txt

build: configure
	cmake --build $(BUILD) -j $(JOBS)

test: build
	ctest --test-dir $(BUILD) --output-on-failure -j $(JOBS)

demo: build
	PYTHONPATH=$(BUILD)/python $(PYTHON) -m sylva demo -o $(OUT)

bench: build
	PYTHONPATH=$(BUILD)/python $(PYTHON) tests/bench/run_benchmarks.py --build $(BUILD)

eval: build
	PYTHONPATH=$(BUILD)/python $(PYTHON) -m sylva eval all --json out/eval.json

# The API references (Doxygen for the C++ headers, Sphinx for the Python package) in $(BUILD)/docs;
# any warning or undocumented public name fails it.
docs: build
	$(PYTHON) scripts/build_docs.py --build $(BUILD)

install-venv: deps
	$(PYTHON) -m venv --system-site-packages .venv
	.venv/bin/pip install --no-build-isolation .

clean:
	rm -rf $(BUILD)
