find_package(GTest CONFIG REQUIRED)
include(GoogleTest)

# Real meshes from Debian's libcgal-demo (extracted once at configure time).
set(CGAL_DATA_TARBALL /usr/share/doc/libcgal-dev/data.tar.gz)
set(VOLSEG_TESTDATA_DIR ${CMAKE_BINARY_DIR}/testdata)
set(VOLSEG_REAL_MESHES elephant.off fandisk.off knot1.off lion.off armadillo.off camel.off)
if(EXISTS ${CGAL_DATA_TARBALL} AND NOT EXISTS ${VOLSEG_TESTDATA_DIR}/data/meshes/camel.off)
  set(_patterns)
  foreach(m ${VOLSEG_REAL_MESHES})
    list(APPEND _patterns data/meshes/${m})
  endforeach()
  file(ARCHIVE_EXTRACT INPUT ${CGAL_DATA_TARBALL} DESTINATION ${VOLSEG_TESTDATA_DIR}
       PATTERNS ${_patterns})
endif()

add_library(volseg_test_support STATIC test_support.cpp plan_check.cpp)
target_link_libraries(volseg_test_support PUBLIC volseg::core GTest::gtest)
target_include_directories(volseg_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
                           ${CMAKE_SOURCE_DIR}/core/src)
target_compile_definitions(volseg_test_support PUBLIC
  VOLSEG_TESTDATA_DIR="${VOLSEG_TESTDATA_DIR}/data/meshes"
  VOLSEG_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  VOLSEG_CLI_PATH="$<TARGET_FILE:volseg>")

# One test executable per module: tests/<module>_test.cpp mirrors core/src/<module>.cpp, and
# tests/<folder>/<algorithm>_test.cpp mirrors core/src/<folder>/<algorithm>.cpp. File names are
# the executable names, so they must be unique across folders.
file(GLOB_RECURSE VOLSEG_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
list(FILTER VOLSEG_TEST_SOURCES EXCLUDE REGEX "/tests/node/")
foreach(src ${VOLSEG_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE volseg_test_support volseg_warnings GTest::gtest_main GTest::gmock)
  add_dependencies(${name} volseg)
  if(name STREQUAL "io_obj_test")  # compares the reader's coordinates with tinyobjloader's LoadObj
    target_link_libraries(${name} PRIVATE tinyobjloader::tinyobjloader_double)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900)
endforeach()

# bench/ab.sh (alternating runs of two builds) with stand-in builds.
add_test(NAME BenchTools.AbScriptComparesAlternatingRuns
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/ab_test.sh ${PROJECT_SOURCE_DIR}/bench/ab.sh)

# bench/regress.py (benchmark rows re-run against their recorded runs) with a stand-in build.
add_test(NAME BenchTools.RegressFlagsALostPlanOrMoreSplits
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/regress_test.sh ${PROJECT_SOURCE_DIR}/bench/regress.py)

# bench/prepare_inputs' repair of (near) zero-area faces, checked with the CLI's validation.
add_test(NAME BenchTools.PrepareInputsFixesDegenerateFaces
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/prepare_inputs_test.sh $<TARGET_FILE:prepare_inputs>
                 $<TARGET_FILE:volseg>)

# bench/prusa_check.py (the benchmark's PrusaSlicer check of every run's part files) tells a
# clean file from one PrusaSlicer repairs or cannot load.
add_test(NAME BenchTools.PrusaCheckFlagsWhatPrusaSlicerRepairs
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/prusa_check_test.sh ${PROJECT_SOURCE_DIR}/bench/prusa_check.py)

# The REST face's answers against docs/openapi.yaml (Prism's validating proxy) and
# its event stream through a real EventSource; npm packages pinned in tests/node/.
add_test(NAME RestContract.AnswersMatchOpenApiAndEventSourceStops
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/rest_contract_test.sh $<TARGET_FILE:volseg-server> ${PROJECT_SOURCE_DIR})
set_tests_properties(RestContract.AnswersMatchOpenApiAndEventSourceStops PROPERTIES TIMEOUT 600)
