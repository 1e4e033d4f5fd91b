// Arguments shared by the commands that judge one recording against one template
// (`kinemo eval`, `kinemo reps`): FILE, --template, --json and the input options, and
// loading both. One place, so the two commands cannot drift apart.
#pragma once

#include <string>

#include "command.h"
#include "kinemo/core/motion.h"
#include "kinemo/eval/template.h"

namespace kinemo::cli {

struct TemplateInputArgs {
  std::string file, template_file;
  bool json = false;
  InputOptions input;
};

inline void AddTemplateInputArgs(CLI::App* cmd, TemplateInputArgs* args) {
  cmd->add_option("FILE", args->file, "motion file")->required();
  cmd->add_option("--template", args->template_file, "template JSON (kinemo template build)")->required();
  cmd->add_flag("--json", args->json, "machine-readable output");
  AddInputOptions(cmd, &args->input);
}

struct TemplateInput {
  eval::MotionTemplate t;
  Motion motion;
};

inline TemplateInput LoadTemplateInput(const TemplateInputArgs& args) {
  eval::MotionTemplate t = eval::LoadTemplate(args.template_file);
  Motion motion = io::ReadMotion(args.file, ToReadOptions(args.input));
  return {std::move(t), std::move(motion)};
}

}  // namespace kinemo::cli
