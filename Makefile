# The two commands of the README: `make run` and `make test`. Both install what is missing,
# configure and build first.
BUILD      ?= build
ASAN_BUILD ?= build-asan
JOBS       ?= $(shell nproc 2>/dev/null || echo 2)
PORT       ?= 8080
DATA       ?= ./var

CMAKE_FLAGS ?= -DIDMAT_WERROR=ON

.PHONY: all deps build run test test-s3 test-asan tools lint format clean

all: build

deps:
	@./scripts/install-deps.sh

build: deps
	cmake -S . -B $(BUILD) $(CMAKE_FLAGS)
	cmake --build $(BUILD) -j$(JOBS)

run: build
	$(BUILD)/server/idmatd serve --listen 127.0.0.1 --port $(PORT) --data-dir $(DATA)

# The validators the lint tests run (tests/tools/package-lock.json pins them).
tools: tests/tools/node_modules/.package-lock.json
tests/tools/node_modules/.package-lock.json: tests/tools/package.json tests/tools/package-lock.json
	cd tests/tools && npm ci --no-audit --no-fund --loglevel=error
	@touch $@

# The whole suite includes the labels s3 and pg: the tests on a real Ceph RGW and PostgreSQL 15
# that scripts/test-s3.sh and scripts/test-postgres.sh start (and install when missing) as ctest
# fixtures; ~15 s more once installed. And pgs3: the HTTP suite a second time on those two
# (`ctest -LE pgs3` leaves that copy out).
test: build tools
	cd $(BUILD) && ctest --output-on-failure -j$(JOBS)

# Only the tests on the real engines (labels s3, pg), with their fixtures.
test-s3: build
	cd $(BUILD) && ctest --output-on-failure -j$(JOBS) -L 's3|pg'

# The whole suite again under AddressSanitizer and UndefinedBehaviorSanitizer.
test-asan: deps tools
	cmake -S . -B $(ASAN_BUILD) -DIDMAT_SANITIZE=ON -DCMAKE_BUILD_TYPE=Debug $(CMAKE_FLAGS)
	cmake --build $(ASAN_BUILD) -j$(JOBS)
	cd $(ASAN_BUILD) && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 \
	  UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 ctest --output-on-failure -j$(JOBS)

format:
	clang-format -i $$(git ls-files '*.c' '*.h')

clean:
	rm -rf $(BUILD) $(ASAN_BUILD)
