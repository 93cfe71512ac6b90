# volseg_server_lib: the service (everything but main) so that tests can run a
# server in-process; volseg-server: the executable.
# The REST face: cpp-httplib (Debian's shared build, with OpenSSL) and prometheus-cpp
# for /metrics. GLOBAL: the REST end-to-end test uses httplib's client too.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)
# The Redis job store (redis_job_store.h): hiredis, only inside redis_client.cpp.
pkg_check_modules(HIREDIS REQUIRED IMPORTED_TARGET hiredis)
find_package(prometheus-cpp CONFIG REQUIRED)
file(GLOB VOLSEG_SERVER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(REMOVE_ITEM VOLSEG_SERVER_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/src/main.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/src/worker_main.cpp)
add_library(volseg_server_lib STATIC ${VOLSEG_SERVER_SOURCES})
target_include_directories(volseg_server_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(volseg_server_lib
  PUBLIC volseg::core volseg::proto gRPC::grpc++
  PRIVATE volseg_warnings gRPC::grpc++_reflection spdlog::spdlog nlohmann_json::nlohmann_json
          PkgConfig::HTTPLIB PkgConfig::HIREDIS prometheus-cpp::core OpenSSL::SSL OpenSSL::Crypto)

add_executable(volseg-server src/main.cpp)
target_link_libraries(volseg-server PRIVATE volseg_server_lib volseg_warnings CLI11::CLI11)
# volseg-worker: workers only, on a shared Redis store (docs/service.md, "Several processes").
add_executable(volseg-worker src/worker_main.cpp)
target_link_libraries(volseg-worker PRIVATE volseg_server_lib volseg_warnings CLI11::CLI11)
install(TARGETS volseg-server volseg-worker RUNTIME DESTINATION bin)

# The service benchmark (bench/service_bench.cpp): defined here so that it is
# built only with the server; off by default like every benchmark.
if(VOLSEG_BUILD_BENCH)
  find_package(benchmark CONFIG REQUIRED)
  add_executable(volseg_service_bench ${PROJECT_SOURCE_DIR}/bench/service_bench.cpp)
  target_link_libraries(volseg_service_bench PRIVATE volseg::core volseg_warnings benchmark::benchmark)
  target_compile_definitions(volseg_service_bench PRIVATE
    VOLSEG_CLI_PATH="$<TARGET_FILE:volseg>" VOLSEG_SERVER_PATH="$<TARGET_FILE:volseg-server>")
  add_dependencies(volseg_service_bench volseg volseg-server)
  # The job store's per-job cost, in memory and in Redis (bench/store_bench.cpp).
  add_executable(volseg_store_bench ${PROJECT_SOURCE_DIR}/bench/store_bench.cpp)
  target_link_libraries(volseg_store_bench PRIVATE volseg_server_lib volseg_warnings benchmark::benchmark)
endif()
