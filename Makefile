# rivulet: the two set-up commands are `make run` and `make test`.
JOBS ?= $(shell nproc 2>/dev/null || echo 2)
PRESET ?= release
BUILD := build/$(PRESET)
WERROR := $(if $(CI),ON,OFF)

.PHONY: run test setup build bench clean asan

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

# Leak detection is off: Mesa's GL driver (llvmpipe) keeps allocations to the end of
# the process, which LeakSanitizer reports from frames it cannot name.
asan:
	@ASAN_OPTIONS=detect_leaks=0 $(MAKE) test PRESET=asan

clean:
	rm -rf build
