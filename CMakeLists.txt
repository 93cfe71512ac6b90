cmake_minimum_required(VERSION 3.25)
project(volseg VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Surface-attribute driven volume segmentation for 3D printing")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(VOLSEG_WERROR "Treat warnings as errors" OFF)
option(VOLSEG_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(VOLSEG_BUILD_TESTS "Build the GoogleTest suite" ON)
option(VOLSEG_BUILD_BENCH "Build the Google Benchmark targets" OFF)
# The libFuzzer harnesses alone (fuzz/, scripts/fuzz.sh): a separate clang build.
option(VOLSEG_FUZZ "Build only the libFuzzer harnesses (needs clang)" OFF)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
  set(CMAKE_C_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

# Warnings for our own targets only (third-party headers are SYSTEM includes).
add_library(volseg_warnings INTERFACE)
target_compile_options(volseg_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow=local
                       -Wno-unused-parameter $<$<BOOL:${VOLSEG_WERROR}>:-Werror>)
if(VOLSEG_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# CGAL: we want its headers, not its compiler flags; keep the build quiet.
set(CGAL_DO_NOT_WARN_ABOUT_CMAKE_BUILD_TYPE TRUE)
set(CGAL_DISABLE_GMP OFF)
find_package(CGAL CONFIG REQUIRED)
find_package(Eigen3 CONFIG REQUIRED)
find_package(TBB CONFIG REQUIRED)
include(CGAL_TBB_support)  # CGAL::TBB_support: CGAL_LINKED_WITH_TBB for every core file alike
find_package(draco CONFIG REQUIRED)
find_package(tinyobjloader CONFIG REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(Boost 1.74 REQUIRED COMPONENTS graph)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIB3MF REQUIRED IMPORTED_TARGET lib3MF)
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)  # 3MF: zip sizes, slicer paint, painted output
find_package(EXPAT REQUIRED)                              # 3MF model XML (slicer paint)
find_path(TETGEN_INCLUDE_DIR tetgen.h REQUIRED)
find_library(TETGEN_LIBRARY NAMES tet REQUIRED)
add_library(tetgen::tetgen UNKNOWN IMPORTED)
set_target_properties(tetgen::tetgen PROPERTIES IMPORTED_LOCATION "${TETGEN_LIBRARY}"
                      INTERFACE_INCLUDE_DIRECTORIES "${TETGEN_INCLUDE_DIR}"
                      INTERFACE_COMPILE_DEFINITIONS TETLIBRARY)

# The service: protocol, server and the client's remote commands.
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(spdlog CONFIG REQUIRED)
find_package(OpenSSL REQUIRED)  # SHA-256 of streamed parts

if(VOLSEG_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
  add_subdirectory(proto)
  add_subdirectory(fuzz)
  return()
endif()

add_subdirectory(core)
add_subdirectory(proto)
add_subdirectory(server)
add_subdirectory(client)

if(VOLSEG_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
  # The service suites also need the server and client libraries and the server binary.
  target_link_libraries(server_test PRIVATE volseg_server_lib)
  target_link_libraries(service_e2e_test PRIVATE volseg_client)
  target_compile_definitions(service_e2e_test PRIVATE VOLSEG_SERVER_PATH="$<TARGET_FILE:volseg-server>")
  add_dependencies(service_e2e_test volseg-server)
  # The README's main-job command, minus install and build: server, submit, parts, stop.
  add_test(NAME quickstart COMMAND ${CMAKE_SOURCE_DIR}/scripts/quickstart.sh)
  set_tests_properties(quickstart PROPERTIES TIMEOUT 300 ENVIRONMENT
    "VOLSEG_QUICKSTART_RUN_ONLY=1;VOLSEG_BUILD_DIR=${CMAKE_BINARY_DIR};VOLSEG_QUICKSTART_OUT=${CMAKE_BINARY_DIR}/quickstart/sample")
  # The REST face end to end: httplib's client, the route table (server/src/http_routes.h).
  foreach(t rest_e2e_test http_service_test)
    target_link_libraries(${t} PRIVATE PkgConfig::HTTPLIB OpenSSL::Crypto)
    target_include_directories(${t} PRIVATE ${CMAKE_SOURCE_DIR}/server/src)
    target_compile_definitions(${t} PRIVATE VOLSEG_SERVER_PATH="$<TARGET_FILE:volseg-server>")
    add_dependencies(${t} volseg-server)
  endforeach()
  # The Redis job store, in-process and as processes, and the job API over both stores,
  # against redis-server processes the tests start (skipped with the reason when
  # redis-server is missing).
  find_program(REDIS_SERVER_PATH redis-server PATHS /usr/bin /usr/sbin)
  foreach(t redis_store_test redis_e2e_test redis_netns_test job_api_test)
    if(NOT TARGET ${t})
      continue()
    endif()
    target_link_libraries(${t} PRIVATE volseg_server_lib)
    target_include_directories(${t} PRIVATE ${CMAKE_SOURCE_DIR}/server/src)
    target_compile_definitions(${t} PRIVATE REDIS_SERVER_PATH="${REDIS_SERVER_PATH}")
    if(NOT t MATCHES "^(redis_store_test|job_api_test)$")  # the process tests: both programs and an HTTP client
      target_link_libraries(${t} PRIVATE PkgConfig::HTTPLIB)
      target_compile_definitions(${t} PRIVATE VOLSEG_SERVER_PATH="$<TARGET_FILE:volseg-server>"
                                 VOLSEG_WORKER_PATH="$<TARGET_FILE:volseg-worker>")
      add_dependencies(${t} volseg-server volseg-worker)
    endif()
  endforeach()
  # The fuzz harnesses over their saved corpora and crash reproducers (fuzz/README.md).
  add_subdirectory(fuzz)
endif()
# bench/: the benchmarks with VOLSEG_BUILD_BENCH; prepare_inputs also with the
# tests (its repair steps are tested).
if(VOLSEG_BUILD_BENCH OR VOLSEG_BUILD_TESTS)
  add_subdirectory(bench)
endif()
