// Shared by the stream and server tests: real UI-PRMD repetitions from data/ui-prmd, a
// template built from the training subjects with the shipped action spec, and recordings
// of several repetitions played back to back.
#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "kinemo/core/motion.h"
#include "kinemo/eval/action_spec.h"
#include "kinemo/eval/template.h"
#include "kinemo/io/motion_io.h"

namespace kinemo::testing {

inline std::filesystem::path DataDir() { return KINEMO_TEST_DATA_DIR; }
inline std::filesystem::path SourceDir() { return DataDir().parent_path(); }

// m07 = standing shoulder abduction, m01 = deep squat; subject s01..s10, repetition e01/e02.
inline std::filesystem::path UiPrmdFile(const std::string& movement, int subject, int repetition,
                                        bool correct) {
  const std::string folder = correct ? "Segmented_Movements" : "Incorrect_Segmented_Movements";
  return DataDir() / "ui-prmd" / folder / "Kinect" / "Positions" /
         fmt::format("{}_s{:02d}_e{:02d}_positions{}.txt.gz", movement, subject, repetition,
                     correct ? "" : "_inc");
}

inline Motion ReadUiPrmd(const std::string& movement, int subject, int repetition, bool correct) {
  return io::ReadMotion(UiPrmdFile(movement, subject, repetition, correct));
}

// Training subjects of the test templates; s08-s10 are held out for the replays.
inline constexpr int kTrainingSubjects = 7;

// A template of `movement` from subjects 1..kTrainingSubjects, correct and incorrect
// recordings, with the repository's action spec (actions/<spec_file>).
// `mirror_to_active_side`, when given, overrides the spec file's setting.
inline eval::MotionTemplate BuildTestTemplate(const std::string& movement,
                                              const std::string& spec_file,
                                              std::optional<bool> mirror_to_active_side = std::nullopt) {
  eval::ActionSpec spec = eval::LoadActionSpec(SourceDir() / "actions" / spec_file);
  if (mirror_to_active_side) spec.mirror_to_active_side = *mirror_to_active_side;
  std::vector<std::string> angles;
  for (const auto& a : spec.angles) angles.push_back(a.name);
  std::vector<eval::TrainingRecording> recordings;
  for (int s = 1; s <= kTrainingSubjects; ++s)
    for (int e = 1; e <= 2; ++e)
      for (const bool correct : {true, false}) {
        eval::TrainingRecording r;
        const Motion motion = ReadUiPrmd(movement, s, e, correct);
        r.series = eval::PrepareSeries(motion, spec, angles);
        r.correct = correct;
        r.subject = fmt::format("s{:02d}", s);
        r.repetition = fmt::format("e{:02d}", e);
        r.source = UiPrmdFile(movement, s, e, correct).filename().string();
        recordings.push_back(std::move(r));
      }
  return eval::BuildTemplate(recordings, spec);
}

// Motions played back to back as one recording: each starts one frame interval after the
// previous one ends (the layout of the first; all must share it).
inline Motion Concatenate(const std::vector<Motion>& parts, double rate_hz = 30.0) {
  Motion out(parts.front().layout_ptr(), rate_hz);
  double offset = 0.0;
  for (const Motion& part : parts) {
    const double t0 = part.time_s(0);
    for (int f = 0; f < part.num_frames(); ++f)
      out.AppendFrame(part.frame(f), part.frame_confidences(f), offset + part.time_s(f) - t0);
    offset = out.time_s(out.num_frames() - 1) + 1.0 / rate_hz;
  }
  return out;
}

}  // namespace kinemo::testing
