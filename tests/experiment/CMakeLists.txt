kinemo_add_test(experiment_test SOURCES paper_test.cc
  DEPS kinemo::experiment nlohmann_json::nlohmann_json)
target_compile_definitions(experiment_test PRIVATE KINEMO_ACTIONS_DIR="${PROJECT_SOURCE_DIR}/actions")
