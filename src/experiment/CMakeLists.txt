# The paper's experiments end to end (issue 9): on top of every other module.
kinemo_add_module(experiment
  SOURCES paper.cc
  DEPS kinemo::core kinemo::io kinemo::optim kinemo::fit kinemo::depth kinemo::eval
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
