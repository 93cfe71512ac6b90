# Benchmarks (off by default: -DVOLSEG_BUILD_BENCH=ON, or the `release` preset).
find_package(benchmark CONFIG REQUIRED)
add_executable(volseg_bench pipeline_bench.cpp)
target_link_libraries(volseg_bench PRIVATE volseg::core volseg_warnings benchmark::benchmark)
target_compile_definitions(volseg_bench PRIVATE
  VOLSEG_TESTDATA_DIR="${CMAKE_BINARY_DIR}/testdata/data/meshes")
