# The real-model benchmark's input preparation (bench/README.md, bench/run.sh);
# built with the tests too (tests/prepare_inputs_test.sh).
add_executable(prepare_inputs prepare_inputs.cpp)
target_link_libraries(prepare_inputs PRIVATE CGAL::CGAL Eigen3::Eigen volseg_warnings)
target_compile_definitions(prepare_inputs PRIVATE CGAL_DISABLE_ROUNDING_MATH_CHECK CGAL_EIGEN3_ENABLED)
if(NOT VOLSEG_BUILD_BENCH)
  return()
endif()

# Benchmarks (off by default: -DVOLSEG_BUILD_BENCH=ON, or the `release` preset).
find_package(benchmark CONFIG REQUIRED)
add_executable(volseg_bench pipeline_bench.cpp)
target_link_libraries(volseg_bench PRIVATE volseg::core volseg_warnings benchmark::benchmark)
target_compile_definitions(volseg_bench PRIVATE
  VOLSEG_TESTDATA_DIR="${CMAKE_BINARY_DIR}/testdata/data/meshes")

# The real-model benchmark's runs (bench/README.md, bench/run.sh).
add_executable(volseg_eval volseg_eval.cpp)
target_link_libraries(volseg_eval PRIVATE volseg::core volseg_warnings nlohmann_json::nlohmann_json CLI11::CLI11)

# TetGen's count and time for given switches on one input (the sizing model's
# measurements, docs/method.md §3.1).
add_executable(tetgen_probe tetgen_probe.cpp)
target_include_directories(tetgen_probe PRIVATE ${PROJECT_SOURCE_DIR}/core/src)
target_link_libraries(tetgen_probe PRIVATE volseg::core volseg_warnings)
