kinemo_add_module(eval
  SOURCES features.cc action_spec.cc internal.cc template.cc evaluate.cc recognition.cc
          repetitions.cc report.cc uiprmd_experiment.cc
  DEPS kinemo::core kinemo::io kinemo::signal kinemo::dtw
  PRIVATE_DEPS nlohmann_json::nlohmann_json fmt::fmt)
# The JSON document of one evaluation (kinemo eval --json, POST /api/v1/evaluate).
target_sources(kinemo_eval PRIVATE evaluation_json.cc)
