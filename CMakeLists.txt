cmake_minimum_required(VERSION 3.22)
project(inspire LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O2 -g1 -DNDEBUG")

option(INSPIRE_NATIVE "Compile for the build machine's CPU (AVX2 etc.)" OFF)
add_compile_options(-Wall -Wextra -Wpedantic -Wno-unused-parameter)
if(INSPIRE_NATIVE)
  add_compile_options(-march=native)
else()
  # x86-64-v2 (SSE4.2/POPCNT) is safe on every machine of this kind; the D3 compare
  # picks AVX2 at run time through function multiversioning where it helps.
  if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
    add_compile_options(-march=x86-64-v2)
  endif()
endif()

# Fuzzing build (make fuzz): clang with libFuzzer and AddressSanitizer, only the mesh loading
# code and the fuzz targets of fuzz/. Configure it in a build folder of its own.
option(INSPIRE_FUZZ "Build only the libFuzzer targets (needs clang)" OFF)
if(INSPIRE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "INSPIRE_FUZZ needs clang: cmake -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(assimp REQUIRED)
find_package(embree 3 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
find_package(pugixml REQUIRED)
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
find_library(QHULL_R qhull_r REQUIRED)
find_library(QHULLCPP qhullcpp REQUIRED)
find_library(MAXFLOW maxflow REQUIRED)

# One static library per source area (src/<area>), globbed so a new .cpp needs no edit
# here. An area without sources yet is an INTERFACE library.
function(inspire_area name)
  cmake_parse_arguments(A "" "" "DEPS" ${ARGN})
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/${name}/*.cpp)
  if(srcs)
    add_library(inspire_${name} STATIC ${srcs})
    target_include_directories(inspire_${name} PUBLIC ${CMAKE_SOURCE_DIR}/src)
    target_link_libraries(inspire_${name} PUBLIC ${A_DEPS})
  else()
    add_library(inspire_${name} INTERFACE)
    target_include_directories(inspire_${name} INTERFACE ${CMAKE_SOURCE_DIR}/src)
    target_link_libraries(inspire_${name} INTERFACE ${A_DEPS})
  endif()
endfunction()

inspire_area(core DEPS Eigen3::Eigen TBB::tbb nlohmann_json::nlohmann_json Threads::Threads)
inspire_area(io DEPS inspire_core assimp::assimp pugixml::pugixml)
if(INSPIRE_FUZZ)
  foreach(f parse_mesh_fuzz load_mesh_fuzz)
    add_executable(${f} ${CMAKE_SOURCE_DIR}/fuzz/${f}.cpp)
    target_link_libraries(${f} PRIVATE inspire_io)
    target_link_options(${f} PRIVATE -fsanitize=fuzzer)
  endforeach()
  return()
endif()
inspire_area(geometry DEPS inspire_core embree)
inspire_area(sampling DEPS inspire_core)
inspire_area(descriptors DEPS inspire_geometry inspire_sampling)
# The local signatures' per-sample folds and checks are loops of run-time length, which -O2's
# "very cheap" vectorizer model leaves scalar; its dynamic model vectorizes them (integer and
# non-reassociated float code: the same results). BM_LocalSignaturesSubsample8 (375 samples, as
# given) 2.65 -> 1.90 ms.
set_source_files_properties(${CMAKE_SOURCE_DIR}/src/descriptors/local_signature.cpp PROPERTIES COMPILE_OPTIONS "-fvect-cost-model=dynamic")
inspire_area(segmentation DEPS inspire_descriptors ${QHULLCPP} ${QHULL_R} ${MAXFLOW})
inspire_area(search DEPS inspire_descriptors)
inspire_area(render DEPS inspire_core PkgConfig::OSMESA)
inspire_area(synth DEPS inspire_io)
inspire_area(library DEPS inspire_io inspire_descriptors inspire_segmentation inspire_search SQLite::SQLite3)
inspire_area(suggest DEPS inspire_library inspire_search inspire_segmentation)
inspire_area(assembly DEPS inspire_suggest inspire_io)
inspire_area(eval DEPS inspire_library inspire_suggest inspire_assembly inspire_render)
inspire_area(server DEPS inspire_suggest inspire_assembly inspire_render PkgConfig::HTTPLIB)
# The commit a build was made from (INSPIRE_COMMIT in inspire_commit.h, for eval --results).
add_custom_target(inspire_commit_id
  COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_SOURCE_DIR} -DOUT=${CMAKE_BINARY_DIR}/generated/inspire_commit.h
          -P ${CMAKE_SOURCE_DIR}/cmake/commit_id.cmake
  BYPRODUCTS ${CMAKE_BINARY_DIR}/generated/inspire_commit.h
  COMMENT "commit id")
inspire_area(cli DEPS inspire_library inspire_suggest inspire_assembly inspire_render inspire_synth inspire_eval inspire_server CLI11::CLI11)

add_dependencies(inspire_cli inspire_commit_id)
target_include_directories(inspire_cli PRIVATE ${CMAKE_BINARY_DIR}/generated)

add_executable(inspire src/main.cpp)
target_link_libraries(inspire PRIVATE inspire_cli)
# The process load_mesh parses files in (io/parser_sandbox.h); every program that loads meshes
# finds it beside itself, so each executable below depends on it.
add_executable(inspire-mesh-worker src/mesh_worker_main.cpp)
target_link_libraries(inspire-mesh-worker PRIVATE inspire_io)
add_dependencies(inspire inspire-mesh-worker)

# Tests mirror sources: tests/<area>/<algo>_test.cpp -> executable <algo>_test linked to
# that area's library.
enable_testing()
include(GoogleTest)
# Shared test helpers (tiny meshes in code, the unpacked LPSB data), compiled once.
add_library(inspire_test_util STATIC ${CMAKE_SOURCE_DIR}/tests/test_util.cpp)
target_include_directories(inspire_test_util PUBLIC ${CMAKE_SOURCE_DIR}/tests)
target_link_libraries(inspire_test_util PUBLIC inspire_core)
target_compile_definitions(inspire_test_util PRIVATE
  INSPIRE_SOURCE_DIR="${CMAKE_SOURCE_DIR}" INSPIRE_BINARY_DIR="${CMAKE_BINARY_DIR}")
file(GLOB test_areas LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/*)
foreach(dir ${test_areas})
  if(IS_DIRECTORY ${dir})
    get_filename_component(area ${dir} NAME)
    file(GLOB tests CONFIGURE_DEPENDS ${dir}/*_test.cpp)
    foreach(t ${tests})
      get_filename_component(tname ${t} NAME_WE)
      add_executable(${tname} ${t})
      # inspire_synth: every test may build part-labeled models in code.
      target_link_libraries(${tname} PRIVATE inspire_${area} inspire_synth inspire_test_util GTest::gtest_main)
      target_compile_definitions(${tname} PRIVATE
        INSPIRE_SOURCE_DIR="${CMAKE_SOURCE_DIR}" INSPIRE_BINARY_DIR="${CMAKE_BINARY_DIR}"
        INSPIRE_EXE="$<TARGET_FILE:inspire>")
      add_dependencies(${tname} inspire-mesh-worker)
      if(area STREQUAL "cli")
        add_dependencies(${tname} inspire)
      endif()
      gtest_discover_tests(${tname} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${area})
    endforeach()
  endif()
endforeach()

# Browser end-to-end test of `inspire serve` (tests/web/e2e.mjs: Debian chromium driven by
# playwright-core from web/node_modules; the UI is built into ${CMAKE_BINARY_DIR}/web by
# `make web`). Exit code 77 = skipped when the UI, chromium or node modules are absent.
find_program(NODE_EXECUTABLE node)
if(NODE_EXECUTABLE)
  add_test(NAME web_e2e COMMAND ${NODE_EXECUTABLE} ${CMAKE_SOURCE_DIR}/tests/web/e2e.mjs ${CMAKE_BINARY_DIR})
  set_tests_properties(web_e2e PROPERTIES LABELS web SKIP_RETURN_CODE 77 TIMEOUT 900 RUN_SERIAL TRUE)
  # `inspire eval ... --report` pages, one per kind, in chromium (tests/web/reports.mjs).
  add_test(NAME eval_reports COMMAND ${NODE_EXECUTABLE} ${CMAKE_SOURCE_DIR}/tests/web/reports.mjs ${CMAKE_BINARY_DIR})
  set_tests_properties(eval_reports PROPERTIES LABELS web SKIP_RETURN_CODE 77 TIMEOUT 600)
endif()
# Indexing on a Slurm cluster (tests/cli/slurm_index_test.sh: a single-node cluster of Debian's
# munge, slurmctld and slurmd under a temporary folder runs scripts/slurm/index_array.sh).
# Exit code 77 = skipped, only when Slurm is not installed and CI is unset.
add_test(NAME slurm_index COMMAND bash ${CMAKE_SOURCE_DIR}/tests/cli/slurm_index_test.sh ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR})
set_tests_properties(slurm_index PROPERTIES LABELS cli SKIP_RETURN_CODE 77 TIMEOUT 300 RUN_SERIAL TRUE)
# The Blender add-on (blender/inspire_addon) in Blender's background mode against a real
# `inspire serve` (tests/blender/run_addon_test.sh). 77 = skipped: Blender absent and CI unset.
add_test(NAME blender_addon COMMAND sh ${CMAKE_SOURCE_DIR}/tests/blender/run_addon_test.sh ${CMAKE_BINARY_DIR})
set_tests_properties(blender_addon PROPERTIES LABELS blender SKIP_RETURN_CODE 77 TIMEOUT 300)

# Benchmarks: bench/<name>_bench.cpp
file(GLOB benches CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/bench/*_bench.cpp)
foreach(b ${benches})
  get_filename_component(bname ${b} NAME_WE)
  add_executable(${bname} ${b})
  target_link_libraries(${bname} PRIVATE inspire_cli inspire_test_util benchmark::benchmark)
  add_dependencies(${bname} inspire-mesh-worker)
endforeach()
