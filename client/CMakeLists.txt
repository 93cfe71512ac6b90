# The `volseg` command line: local commands now; the gRPC client joins later.
add_executable(volseg src/main.cpp src/progress.cpp src/plots.cpp)
target_link_libraries(volseg PRIVATE volseg::core volseg_warnings CLI11::CLI11 nlohmann_json::nlohmann_json)
install(TARGETS volseg RUNTIME DESTINATION bin)
