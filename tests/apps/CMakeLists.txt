# End-to-end tests of the CLI binary: exit codes, messages, JSON keys (README.md).
kinemo_add_test(cli_test SOURCES cli_test.cc DEPS kinemo::kinemo nlohmann_json::nlohmann_json)
target_compile_definitions(cli_test PRIVATE KINEMO_CLI_PATH="$<TARGET_FILE:kinemo_cli>")
add_dependencies(cli_test kinemo_cli)
