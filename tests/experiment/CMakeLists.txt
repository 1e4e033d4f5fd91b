# The reduced paper run takes about a minute (release and asan alike): start it first.
kinemo_add_test(experiment_test COST 80 SOURCES paper_test.cc
  DEPS kinemo::experiment nlohmann_json::nlohmann_json)
target_compile_definitions(experiment_test PRIVATE KINEMO_ACTIONS_DIR="${PROJECT_SOURCE_DIR}/actions")
