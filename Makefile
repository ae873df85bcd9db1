# Inspire: `make demo` and `make test` are the two entry points (see README.md).
BUILD ?= build
JOBS ?= $(shell nproc)
APT_PACKAGES := build-essential cmake ninja-build pkg-config zstd \
  libassimp-dev libembree-dev libeigen3-dev libnanoflann-dev libtbb-dev libsqlite3-dev \
  nlohmann-json3-dev libcpp-httplib-dev libcli11-dev libqhull-dev \
  libmaxflow-dev libpugixml-dev libgtest-dev libgmock-dev libbenchmark-dev libosmesa6-dev libstb-dev libcgal-dev \
  chromium blender slurmctld slurmd slurm-client munge

.PHONY: all deps configure build test demo bench data clean web loadtest fuzz fuzz-deps

all: build

# Idempotent: installs only the Debian packages that are missing.
deps:
	@missing=""; for p in $(APT_PACKAGES); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  echo "deps: installing$$missing"; \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq $$missing; \
	else echo "deps: all Debian packages present"; fi

$(BUILD)/build.ninja:
	cmake -S . -B $(BUILD) -G Ninja

configure: deps $(BUILD)/build.ninja

build: configure
	cmake --build $(BUILD) -j $(JOBS)

# Unpacks the shared data sets into the build tree (never into the repository): the labeled
# library, the broad collection and the game assets (tests of the loader read every file of them).
SHARED_DATA := ../shared/data
data: $(BUILD)/data/lpsb/.unpacked $(BUILD)/data/shapes/.unpacked $(BUILD)/data/assets/.unpacked
$(BUILD)/data/%/.unpacked:
	@tar_file=$(SHARED_DATA)/$(if $(filter assets,$*),assets-cc0,$*-dev).tar.zst; \
	if [ -f $$tar_file ]; then mkdir -p $(BUILD)/data && tar --zstd -xf $$tar_file -C $(BUILD)/data && touch $@; \
	else echo "data: $$tar_file is absent; the tests that need it will be skipped"; fi

# The web UI (web/: three.js + Vite), built into the build tree; node modules only from the
# committed package-lock.json.
WEB_SOURCES := web/index.html web/vite.config.js $(wildcard web/src/*.js web/src/*.css)
web: $(BUILD)/web/index.html
web/node_modules/.package-lock.json: web/package.json web/package-lock.json
	cd web && npm ci --no-audit --no-fund
	@touch $@
$(BUILD)/web/index.html: web/node_modules/.package-lock.json $(WEB_SOURCES)
	cd web && npx vite build --logLevel warn --outDir $(abspath $(BUILD))/web --emptyOutDir

test: build web data
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS) --timeout 900

# The full load test (20 sessions for 60 s on the demo library); `make test` runs it for 6 s.
loadtest: build
	$(BUILD)/inspire demo --workdir $(BUILD)/demo >/dev/null
	INSPIRE_LOAD_SECONDS=$(or $(LOAD_SECONDS),60) INSPIRE_LOAD_LIBRARY=$(abspath $(BUILD))/demo/default.inspire \
	  $(BUILD)/server_load_test --gtest_filter=ServerLoad.*

bench: build data
	$(BUILD)/inspire eval retrieval --library-data $(BUILD)/data/lpsb --json
	@for b in $(BUILD)/*_bench; do [ -x $$b ] && $$b; done

PORT ?= 8080
demo: build web
	$(BUILD)/inspire demo --workdir $(BUILD)/demo
	@mkdir -p $(BUILD)/demo/watch
	@echo "demo: starting the tool on the default library; open the URL below, token and all (Ctrl-C stops)"
	$(BUILD)/inspire serve --library $(BUILD)/demo/default.inspire --port $(PORT) --watch $(BUILD)/demo/watch

# Fuzzing (clang's libFuzzer with AddressSanitizer, in a build folder of its own):
#   make fuzz                              load_mesh, the product's entry point, for 10 minutes
#   make fuzz FUZZ_TARGET=parse_mesh_fuzz  the parser in process (finds parser crashers)
#   make fuzz FUZZ_SECONDS=60
# Starts from tests/fuzz/corpus (every format, and the crashers found so far). A crash of the
# target lands in $(FUZZ_BUILD)/artifacts (tests/fuzz/corpus_tool.py to-file turns it into a
# mesh file); inputs that crashed the parser worker (refused cleanly) are kept as mesh files in
# $(FUZZ_BUILD)/parser-crashers, to add to tests/fuzz/corpus/crashers.
FUZZ_BUILD ?= build-fuzz
FUZZ_TARGET ?= load_mesh_fuzz
FUZZ_SECONDS ?= 600
FUZZ_PACKAGES := clang libclang-rt-dev python3
fuzz-deps:
	@$(MAKE) --no-print-directory deps APT_PACKAGES="$(FUZZ_PACKAGES)"
fuzz: build fuzz-deps
	cmake -S . -B $(FUZZ_BUILD) -G Ninja -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ -DINSPIRE_FUZZ=ON
	cmake --build $(FUZZ_BUILD) -j $(JOBS)
	python3 tests/fuzz/corpus_tool.py to-inputs tests/fuzz/corpus $(FUZZ_BUILD)/corpus-$(FUZZ_TARGET)
	@mkdir -p $(FUZZ_BUILD)/artifacts
	INSPIRE_MESH_WORKER=$(abspath $(BUILD))/inspire-mesh-worker INSPIRE_FUZZ_CRASHERS=$(abspath $(FUZZ_BUILD))/parser-crashers \
	  ASAN_OPTIONS=detect_leaks=0 \
	  $(FUZZ_BUILD)/$(FUZZ_TARGET) -max_total_time=$(FUZZ_SECONDS) -max_len=65536 -timeout=30 -rss_limit_mb=4096 \
	  -print_final_stats=1 -artifact_prefix=$(FUZZ_BUILD)/artifacts/ $(FUZZ_BUILD)/corpus-$(FUZZ_TARGET)

clean:
	rm -rf $(BUILD) $(FUZZ_BUILD)
