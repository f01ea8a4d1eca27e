# rivulet: the two set-up commands are `make run` and `make test`.
JOBS ?= $(shell nproc 2>/dev/null || echo 2)
PRESET ?= release
BUILD := build/$(PRESET)
WERROR := $(if $(CI),ON,OFF)

.PHONY: run test setup build bench clean asan fuzz

setup:
	@./scripts/setup.sh

build: setup
	@cmake --preset $(PRESET) -DRIVULET_WERROR=$(WERROR) >/dev/null
	@cmake --build $(BUILD) -j $(JOBS)

run: build
	./$(BUILD)/rivulet run cascade --out out/cascade --overwrite

test: build
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS) --timeout 600

bench: build
	./$(BUILD)/rivulet bench step

# The test suite under ASan and UBSan (float-cast-overflow included), halting on the
# first report; leak detection off (Mesa's GL driver): scripts/sanitize.sh.
asan:
	@JOBS=$(JOBS) ./scripts/sanitize.sh

# The libFuzzer harnesses (clang), FUZZ_ARGS for scripts/fuzz.sh (default 20 s each):
# make fuzz FUZZ_ARGS="--runs 1000000 scene"
fuzz:
	@./scripts/fuzz.sh $(FUZZ_ARGS)

clean:
	rm -rf build
