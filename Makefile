# Set-up and the project's jobs. A fresh machine needs only python3, gcc and make.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
CORE_STAMP := $(VENV)/.core-installed
STAMP := $(VENV)/.installed
BENCH_STAMP := $(VENV)/.bench-installed

.PHONY: demo test bench figures fuzz clean cross-compiler browser c-lint docs serve firmware

# demo needs the core and its figure (the plots extra); test adds the suite's packages
$(CORE_STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[plots]'
	touch $(CORE_STAMP)

$(STAMP): $(CORE_STAMP)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test]'
	touch $(STAMP)

$(BENCH_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[bench]'
	touch $(BENCH_STAMP)

## demo: set up, generate the unicycle controller and simulate it (figure in build/)
demo: $(CORE_STAMP)
	$(BIN)/gradflow-gen models/unicycle_stabilize.yaml -o build
	$(BIN)/gradflow-gen simulate models/unicycle_stabilize.yaml -o build --mode all \
		--csv build/unicycle_stabilize.csv --plot build/unicycle_stabilize.png

## cross-compiler: Debian's arm-none-eabi-gcc and qemu-system-arm for the firmware tests,
## where root may install them
cross-compiler:
	@{ command -v arm-none-eabi-gcc >/dev/null && command -v qemu-system-arm >/dev/null; } || { \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q \
	      gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm; \
	  else echo "arm-none-eabi-gcc or qemu-system-arm is missing and this user cannot" \
	    "install them: the cross-compile and emulated-target tests will be skipped"; fi; }

## browser: Debian's chromium and chromium-driver for the docs site's browser test, where
## root may install them
browser:
	@{ command -v chromium >/dev/null && command -v chromedriver >/dev/null; } || { \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    { apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q \
	      chromium chromium-driver; } || echo "apt could not install chromium:" \
	      "the docs site's browser test will be skipped"; \
	  else echo "chromium or chromedriver is missing and this user cannot install them:" \
	    "the docs site's browser test will be skipped"; fi; }

## c-lint: Debian's cppcheck for the static C's lint test, where root may install it
c-lint:
	@command -v cppcheck >/dev/null || { \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    { apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q cppcheck; } \
	      || echo "apt could not install cppcheck: the static C's cppcheck test will be skipped"; \
	  else echo "cppcheck is missing and this user cannot install it: the static C's" \
	    "cppcheck test will be skipped"; fi; }

## docs: the documentation site in build/docs (warnings are errors)
docs: $(STAMP)
	$(BIN)/python -m sphinx -E -W --keep-going -b html docs build/docs

## serve: the site at http://127.0.0.1:8000/ (its search shows excerpts, which a page
## opened from file:// cannot fetch); PORT=... for another port
PORT ?= 8000
serve: docs
	@echo "the documentation at http://127.0.0.1:$(PORT)/ (Ctrl-C stops it)"
	$(BIN)/python -m http.server --bind 127.0.0.1 --directory build/docs $(PORT)

## firmware: MODEL's controller and plant loop for QEMU's mps2-an386 (Cortex-M4F, float),
## in build/firmware/<name>-m4f.elf, run under QEMU
MODEL ?= models/unicycle_stabilize.yaml
# MODEL reaches the recipe through the environment, quoted by the shell: a file name with
# ; or $( ) in it is a name, never a command.
firmware: export GRADFLOW_FIRMWARE_MODEL = $(MODEL)
firmware: $(STAMP) cross-compiler
	$(BIN)/python examples/firmware/build.py "$$GRADFLOW_FIRMWARE_MODEL" --run

## test: set up if needed and run the whole suite
test: $(STAMP) cross-compiler browser c-lint
	$(BIN)/python -m pytest -q -n 2 --dist loadgroup

## bench: the benchmarks, written to benchmarks/RESULTS.md
bench: $(BENCH_STAMP) cross-compiler
	$(BIN)/python benchmarks/run.py
	$(BIN)/python benchmarks/controller.py
	$(BIN)/python benchmarks/robots.py
	$(BIN)/python benchmarks/obstacles.py
	$(BIN)/python benchmarks/sweep.py
	$(BIN)/python benchmarks/narrow_gaps.py
	$(BIN)/python benchmarks/firmware.py
	$(BIN)/python benchmarks/degree4.py
	$(BIN)/python benchmarks/parking.py
	$(BIN)/python benchmarks/batches.py

## figures: regenerate docs/figures/ (the README's gallery)
figures: $(STAMP)
	$(BIN)/python docs/figures.py docs/figures

## fuzz: the hypothesis fuzzers with many more examples than the suite runs
fuzz: $(STAMP)
	GRADFLOW_FUZZ_EXAMPLES=20000 $(BIN)/python -m pytest -q tests/test_fuzz.py

clean:
	rm -rf build .pytest_cache .hypothesis benchmarks/out
