# GoogleTest under CTest. The folders mirror the code's layout (compute/,
# core/, io/, method/, analysis/, render/, tools/); support/ holds shared test
# helpers. The renderer's tests are an executable of their own, as the
# renderer is a library of its own.
find_package(GTest REQUIRED)
include(GoogleTest)

set(KEYSMITH_TEST_DEFINITIONS
    KEYSMITH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    KEYSMITH_DATA_DIR="${KEYSMITH_DATA_DIR}"
    KEYSMITH_BINARY="$<TARGET_FILE:keysmith>"
    KEYSMITH_BENCH_BINARY="$<TARGET_FILE:bench>")

file(GLOB_RECURSE KEYSMITH_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(FILTER KEYSMITH_TEST_SOURCES EXCLUDE REGEX "/fuzz/")  # libFuzzer harnesses: tests/fuzz
list(FILTER KEYSMITH_TEST_SOURCES EXCLUDE REGEX "/render/")
list(FILTER KEYSMITH_TEST_SOURCES EXCLUDE REGEX "/consumer/")  # a project of its own (scripts/install_check.sh)
add_executable(keysmith_tests ${KEYSMITH_TEST_SOURCES})
target_link_libraries(keysmith_tests PRIVATE keysmith_cli GTest::gtest GTest::gtest_main)
target_compile_definitions(keysmith_tests PRIVATE ${KEYSMITH_TEST_DEFINITIONS})
add_dependencies(keysmith_tests keysmith bench)
# Test tiers, one CTest label each (scripts/test.sh, scripts/sanitize.sh):
#   fast       unit tests of the library's parts on small data: under a minute on 2 cores
#   slow       whole commands, batches, memory, the bundled example end to end
#   real-data  the characters of data/ (full heads, cross-character pairs, published numbers)
#   vulkan     the Vulkan backend (lavapipe in CI)
#   external   other programs: Blender, three.js, Slurm, the installed package, Python
#   study      measurements that print tables for EVALUATION.md (not run by scripts/test.sh)
# `ctest -L fast` is the quick check; `ctest -LE study` everything CI runs. A
# gtest test takes the first tier whose patterns its name matches, in the
# order below, else fast.
set(KEYSMITH_STUDY_TESTS "AnchorStudy.*:CorrespondenceStudy.*")
set(KEYSMITH_REAL_DATA_TESTS
    "*RealData*:FullHeadParity.*:CrossCharacterParity.*:MarkersAuto.RealMakeHuman*:GltfIo.ReadsRealFiles*:GltfIo.SparseIdentity*:Pairs.ReadsRealPairsFile:Pairs.AutomaticMatchingOfMakeHumanToIct*:Markers.ReadsTheSharedFormat")
set(KEYSMITH_VULKAN_TESTS "*Vulkan*:BackendParity.*")
set(KEYSMITH_SLOW_TESTS
    "Cli.*:BatchJobs.*:*Memory*:CpuBackend.RetargetOfTheBundledFace*:CpuBackend.ResultsDependOn*:MarkersAuto.*:MarkersCli.*:PublicApi.*:JobApi.*")
set(tiers study real-data vulkan slow)
set(labels_study study)
set(labels_real-data real-data)
set(labels_vulkan vulkan)
set(labels_slow slow)
set(patterns_study ${KEYSMITH_STUDY_TESTS})
set(patterns_real-data ${KEYSMITH_REAL_DATA_TESTS})
set(patterns_vulkan ${KEYSMITH_VULKAN_TESTS})
set(patterns_slow ${KEYSMITH_SLOW_TESTS})
set(earlier "")
foreach(tier IN LISTS tiers)
  set(filter "${patterns_${tier}}")
  if(earlier)
    string(APPEND filter "-${earlier}")
  endif()
  gtest_discover_tests(keysmith_tests TEST_FILTER "${filter}" TEST_LIST keysmith_${tier}_tests DISCOVERY_TIMEOUT 60
                       PROPERTIES TIMEOUT 600 LABELS "${labels_${tier}}")
  if(earlier)
    string(APPEND earlier ":")
  endif()
  string(APPEND earlier "${patterns_${tier}}")
endforeach()
gtest_discover_tests(keysmith_tests TEST_FILTER "-${earlier}" TEST_LIST keysmith_fast_tests DISCOVERY_TIMEOUT 60
                     PROPERTIES TIMEOUT 600 LABELS fast)
# The same gtest filter for a test binary run by hand (scripts/sanitize.sh's fast tier).
file(WRITE ${PROJECT_BINARY_DIR}/fast_tier_filter.txt "-${earlier}\n")
# The fast backend's tests call its inline SIMD helpers (compute/cpu/simd.h)
# directly; as in compute/, GCC's note on the vector type's ABI is moot there.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/compute/test_cpu_backend.cpp PROPERTIES COMPILE_OPTIONS -Wno-psabi)

file(GLOB KEYSMITH_RENDER_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/render/*.cpp)
add_executable(keysmith_render_tests ${KEYSMITH_RENDER_TEST_SOURCES})
target_link_libraries(keysmith_render_tests PRIVATE keysmith_render GTest::gtest GTest::gtest_main)
target_compile_definitions(keysmith_render_tests PRIVATE ${KEYSMITH_TEST_DEFINITIONS})
add_dependencies(keysmith_render_tests keysmith keysmith-render)
gtest_discover_tests(keysmith_render_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600 LABELS slow)

# Includes run downwards only (README, "Architecture").
add_test(NAME Layering.IncludesRunDownwards
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layering_check.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(Layering.IncludesRunDownwards PROPERTIES LABELS fast)

# A private single-node Slurm runs 4 shards of a retarget as a job array and
# merges them (scripts/slurm_demo.sh); skipped (exit 77) where Slurm cannot
# be set up, except under CI.
add_test(NAME Cluster.SlurmShardsMergeToTheSingleRun
         COMMAND ${CMAKE_COMMAND} -E env KEYSMITH_DATA=${KEYSMITH_DATA_DIR} bash ${PROJECT_SOURCE_DIR}/scripts/slurm_demo.sh)
set_tests_properties(Cluster.SlurmShardsMergeToTheSingleRun PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)

# The bad-input corpus (tests/corpus): malformed files for every reader and
# command, each with its exit code, the words of its one-line error, and
# nothing left behind, generated where the test runs.
add_test(NAME Corpus.BadInputsAreRefusedCleanly
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/corpus/run.sh $<TARGET_FILE:keysmith> ${CMAKE_CURRENT_BINARY_DIR}/corpus)
set_tests_properties(Corpus.BadInputsAreRefusedCleanly PROPERTIES TIMEOUT 600)
add_test(NAME Corpus.FullDiskIsAnErrorAndLeavesNothing
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/corpus/full_disk.sh $<TARGET_FILE:keysmith>
                 $<TARGET_FILE:keysmith-render> ${PROJECT_SOURCE_DIR})
set_tests_properties(Corpus.FullDiskIsAnErrorAndLeavesNothing PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120)

# Artists' tools (tests/blender): keysmith's GLB through Debian's Blender 3.4
# and back with Blender's default export keeps every vertex, its order and
# every shape, and serves as a target with the original markers; a file
# without normals comes back split and is refused. Debian's python3 (with
# python3-numpy), not another python3 on the PATH. Skipped (exit 77) without
# Blender, except under CI.
add_test(NAME Blender.RoundTripKeepsVerticesShapesAndResults
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/blender/test_roundtrip.py
                 --keysmith $<TARGET_FILE:keysmith>)
set_tests_properties(Blender.RoundTripKeepsVerticesShapesAndResults PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)

# three.js (tests/threejs): its GLTFLoader, headless in Node.js, finds every
# morph target by name, the normals and morph normals, and the object where
# the target's node put it. Skipped (exit 77) without the npm package, except
# under CI.
add_test(NAME ThreeJs.LoadsMorphTargetsNormalsAndPlacement
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/threejs/run.sh $<TARGET_FILE:keysmith>)
set_tests_properties(ThreeJs.LoadsMorphTargetsNormalsAndPlacement PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
# The Blender add-on (clients/blender), installed from its zip: its Retarget
# gives the target the command line's shape keys, in-process through the
# Python module and through the command line.
add_test(NAME Blender.AddonRetargetsLikeTheCommandLine
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/blender/test_addon.py --keysmith $<TARGET_FILE:keysmith>
                 $<$<TARGET_EXISTS:keysmith_python>:--python-module=${PROJECT_BINARY_DIR}/python>)
set_tests_properties(Blender.AddonRetargetsLikeTheCommandLine PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)

# The Python module (clients/python): numpy in and out, the command line's
# bytes, defaults and errors, the GIL released. Debian's python3, which the
# module is built for.
if(TARGET keysmith_python)
  add_test(NAME Python.ModuleRetargetsLikeTheCommandLine
           COMMAND ${CMAKE_COMMAND} -E env PYTHONPATH=${PROJECT_BINARY_DIR}/python
                   /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python/test_module.py --keysmith $<TARGET_FILE:keysmith>
                   --data ${KEYSMITH_DATA_DIR})
  set_tests_properties(Python.ModuleRetargetsLikeTheCommandLine PROPERTIES TIMEOUT 300)
endif()

# Every kind of JSON report against its schema (docs/schemas/).
add_test(NAME Reports.EveryReportMatchesItsSchema
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/reports/check_reports.sh $<TARGET_FILE:keysmith>
                 ${CMAKE_CURRENT_BINARY_DIR}/reports)
set_tests_properties(Reports.EveryReportMatchesItsSchema PROPERTIES TIMEOUT 300)

# The installed package: `cmake --install` into a temporary prefix, the
# installed command from another folder, a find_package(keysmith CONFIG)
# consumer, the installed Python module and the Debian package, each giving
# the build tree's bytes (scripts/install_check.sh).
add_test(NAME Install.PrefixConsumerPythonAndDebGiveTheSameBytes
         COMMAND ${CMAKE_COMMAND} -E env KEYSMITH_DATA=${KEYSMITH_DATA_DIR}
                 bash ${PROJECT_SOURCE_DIR}/scripts/install_check.sh ${PROJECT_BINARY_DIR})
set_tests_properties(Install.PrefixConsumerPythonAndDebGiveTheSameBytes PROPERTIES TIMEOUT 600 RUN_SERIAL TRUE)

set_tests_properties(Cluster.SlurmShardsMergeToTheSingleRun Blender.RoundTripKeepsVerticesShapesAndResults
                     ThreeJs.LoadsMorphTargetsNormalsAndPlacement Blender.AddonRetargetsLikeTheCommandLine
                     Install.PrefixConsumerPythonAndDebGiveTheSameBytes PROPERTIES LABELS external)
set_tests_properties(Corpus.BadInputsAreRefusedCleanly Corpus.FullDiskIsAnErrorAndLeavesNothing
                     Reports.EveryReportMatchesItsSchema PROPERTIES LABELS slow)
if(TARGET keysmith_python)
  set_tests_properties(Python.ModuleRetargetsLikeTheCommandLine PROPERTIES LABELS external)
endif()
