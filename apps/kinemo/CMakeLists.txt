# The CLI: main.cc plus one cmd_<name>.cc per subcommand (each registers itself).
file(GLOB command_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.cc)
add_executable(kinemo_cli main.cc ${command_sources})
set_target_properties(kinemo_cli PROPERTIES OUTPUT_NAME kinemo
                                            RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
target_link_libraries(kinemo_cli PRIVATE kinemo::kinemo CLI11::CLI11 nlohmann_json::nlohmann_json
                                         fmt::fmt)
kinemo_set_warnings(kinemo_cli)
kinemo_apply_sanitizers(kinemo_cli)
