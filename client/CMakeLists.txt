# volseg_client: the reference client library of volseg.v1 (and the remote commands).
add_library(volseg_client STATIC src/service_client.cpp src/remote_commands.cpp src/progress.cpp
                          src/health_command.cpp)
target_include_directories(volseg_client PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(volseg_client PUBLIC volseg::core volseg::proto gRPC::grpc++
                      PRIVATE volseg_warnings CLI11::CLI11 nlohmann_json::nlohmann_json)

# The `volseg` command line: local commands, and submit/jobs through volseg-server.
add_executable(volseg src/main.cpp src/inspect_command.cpp src/segment_command.cpp src/mesh_commands.cpp
                      src/plots.cpp)
target_link_libraries(volseg PRIVATE volseg_client volseg::core volseg_warnings CLI11::CLI11 nlohmann_json::nlohmann_json)
install(TARGETS volseg RUNTIME DESTINATION bin)
