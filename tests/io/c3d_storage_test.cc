// The C3D storage variants no bundled sample has: integer coordinates (positive POINT:SCALE)
// and MIPS (big-endian, processor type 86) files. They are written here from the C3D
// user guide's layout (C3D.org, "The C3D File Format User Guide", sections on the header,
// parameter and 3D data sections) by a deliberately small writer, checked first against the
// reader on the one variant the real samples cover (Intel float), then used for the others.
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "kinemo/io/c3d.h"
#include "test_util.h"

namespace kinemo::io {
namespace {

using testing::ReadData;

constexpr std::size_t kBlock = 512;

// The points to store: frames x (3 x n) in millimetres, NaN column = invalid point.
struct C3dContent {
  std::vector<std::string> labels;
  std::vector<Eigen::Matrix3Xd> frames;
  double rate_hz = 100.0;
  std::string units = "mm";
};

class C3dWriter {
 public:
  C3dWriter(bool big_endian, double scale) : big_endian_(big_endian), scale_(scale) {}

  std::string Write(const C3dContent& content) {
    const int points = static_cast<int>(content.labels.size());
    const int frames = static_cast<int>(content.frames.size());
    // Parameter section: the POINT group and its parameters.
    std::string params(4, '\0');
    params[2] = 0;  // number of parameter blocks, filled in below
    params[3] = static_cast<char>(big_endian_ ? 86 : 84);
    AppendGroup(&params, 1, "POINT");
    AppendInt16Parameter(&params, 1, "USED", points);
    AppendFloatParameter(&params, 1, "SCALE", static_cast<float>(scale_));
    AppendFloatParameter(&params, 1, "RATE", static_cast<float>(content.rate_hz));
    AppendInt16Parameter(&params, 1, "FRAMES", frames);
    std::size_t width = 0;
    for (const auto& l : content.labels) width = std::max(width, l.size());
    std::string labels;
    for (const auto& l : content.labels) labels += l + std::string(width - l.size(), ' ');
    AppendCharParameter(&params, 1, "LABELS", labels, {static_cast<int>(width), points});
    AppendCharParameter(&params, 1, "UNITS", content.units, {static_cast<int>(content.units.size())});
    // Last entry: a zero offset ends the list (the reader also stops at a zero name).
    AppendEntryHeader(&params, 0, 0, "");
    const std::size_t parameter_blocks = (params.size() + kBlock - 1) / kBlock;
    params.resize(parameter_blocks * kBlock, '\0');
    params[2] = static_cast<char>(parameter_blocks);
    const int data_block = static_cast<int>(2 + parameter_blocks);

    std::string header(kBlock, '\0');
    header[0] = 2;  // parameters start in block 2
    header[1] = 0x50;
    PutInt16(&header, 2, points);
    PutInt16(&header, 4, 0);  // no analog samples
    PutInt16(&header, 6, 1);
    PutInt16(&header, 8, frames);
    PutFloat(&header, 12, static_cast<float>(scale_));
    PutInt16(&header, 16, data_block);
    PutFloat(&header, 20, static_cast<float>(content.rate_hz));

    std::string data;
    const bool is_float = scale_ < 0.0;
    for (const auto& frame : content.frames)
      for (int i = 0; i < points; ++i) {
        const bool valid = frame.col(i).allFinite();
        for (int a = 0; a < 3; ++a) {
          const double v = valid ? frame(a, i) : 0.0;
          if (is_float) AppendFloat(&data, static_cast<float>(v));
          else AppendInt16(&data, static_cast<int>(std::lround(v / scale_)));
        }
        // Residual word: -1 marks an invalid point; 0 = valid, residual 0, no camera mask.
        if (is_float) AppendFloat(&data, valid ? 0.0f : -1.0f);
        else AppendInt16(&data, valid ? 0 : -1);
      }
    return header + params + data;
  }

 private:
  void PutInt16(std::string* s, std::size_t at, int v) const {
    const auto u = static_cast<std::uint16_t>(static_cast<std::int16_t>(v));
    (*s)[at + (big_endian_ ? 1 : 0)] = static_cast<char>(u & 0xFF);
    (*s)[at + (big_endian_ ? 0 : 1)] = static_cast<char>(u >> 8);
  }
  void PutFloat(std::string* s, std::size_t at, float v) const {
    std::uint32_t u = 0;
    std::memcpy(&u, &v, 4);
    for (int i = 0; i < 4; ++i)
      (*s)[at + (big_endian_ ? 3 - i : i)] = static_cast<char>((u >> (8 * i)) & 0xFF);
  }
  void AppendInt16(std::string* s, int v) const {
    s->append(2, '\0');
    PutInt16(s, s->size() - 2, v);
  }
  void AppendFloat(std::string* s, float v) const {
    s->append(4, '\0');
    PutFloat(s, s->size() - 4, v);
  }
  // name length, group id, name, offset to the next entry (from the offset word itself).
  std::size_t AppendEntryHeader(std::string* s, int name_length, int group_id, const std::string& name) const {
    s->push_back(static_cast<char>(name_length));
    s->push_back(static_cast<char>(group_id));
    s->append(name);
    const std::size_t offset_word = s->size();
    AppendInt16(s, 0);
    return offset_word;
  }
  void FinishEntry(std::string* s, std::size_t offset_word) const {
    s->push_back('\0');  // empty description
    PutInt16(s, offset_word, static_cast<int>(s->size() - offset_word));
  }
  void AppendGroup(std::string* s, int id, const std::string& name) const {
    const std::size_t word = AppendEntryHeader(s, static_cast<int>(name.size()), -id, name);
    FinishEntry(s, word);
  }
  void AppendParameterStart(std::string* s, int group, const std::string& name, int type,
                            const std::vector<int>& dims, std::size_t* word) const {
    *word = AppendEntryHeader(s, static_cast<int>(name.size()), group, name);
    s->push_back(static_cast<char>(type));
    s->push_back(static_cast<char>(dims.size()));
    for (int d : dims) s->push_back(static_cast<char>(d));
  }
  void AppendInt16Parameter(std::string* s, int group, const std::string& name, int v) const {
    std::size_t word = 0;
    AppendParameterStart(s, group, name, 2, {}, &word);
    AppendInt16(s, v);
    FinishEntry(s, word);
  }
  void AppendFloatParameter(std::string* s, int group, const std::string& name, float v) const {
    std::size_t word = 0;
    AppendParameterStart(s, group, name, 4, {}, &word);
    AppendFloat(s, v);
    FinishEntry(s, word);
  }
  void AppendCharParameter(std::string* s, int group, const std::string& name, const std::string& chars,
                           const std::vector<int>& dims) const {
    std::size_t word = 0;
    AppendParameterStart(s, group, name, -1, dims, &word);
    s->append(chars);
    FinishEntry(s, word);
  }

  bool big_endian_;
  double scale_;
};

// The 10 frames of the bundled Vicon file's markers (Intel, float), in millimetres.
C3dContent ViconContent() {
  const C3dDocument doc = ParseC3d(ReadData("c3d/Vicon_10frames.c3d"), "Vicon_10frames.c3d");
  C3dContent content;
  content.labels = doc.labels;
  content.frames = doc.points;
  content.rate_hz = doc.frame_rate_hz;
  // The sample's markers never drop out in these frames; mark a few invalid so the
  // invalid-point path (residual word -1) is exercised in every storage variant.
  for (std::size_t f = 0; f < content.frames.size(); f += 3)
    content.frames[f].col(static_cast<int>(f) % content.frames[f].cols()).setConstant(std::nan(""));
  return content;
}

// Compares two parsed documents point by point (NaN = invalid in both).
void ExpectSamePoints(const C3dDocument& got, const C3dContent& want, double tolerance_mm) {
  ASSERT_EQ(got.points.size(), want.frames.size());
  ASSERT_EQ(got.labels, want.labels);
  int invalid = 0;
  for (std::size_t f = 0; f < want.frames.size(); ++f)
    for (int i = 0; i < want.frames[f].cols(); ++i) {
      const bool valid = want.frames[f].col(i).allFinite();
      ASSERT_EQ(got.points[f].col(i).allFinite(), valid) << "frame " << f << " point " << i;
      if (!valid) {
        ++invalid;
        EXPECT_EQ(got.residuals[f][i], -1.0);
        continue;
      }
      EXPECT_LE((got.points[f].col(i) - want.frames[f].col(i)).cwiseAbs().maxCoeff(), tolerance_mm)
          << "frame " << f << " point " << i;
    }
  // The sample has markers that drop out; the invalid-point path must be exercised.
  EXPECT_GT(invalid, 0);
}

TEST(C3dStorage, TestWriterMatchesTheReaderOnIntelFloat) {
  const C3dContent content = ViconContent();
  const C3dDocument doc = ParseC3d(C3dWriter(false, -0.01).Write(content), "intel_float.c3d");
  EXPECT_EQ(doc.processor_type, 84);
  ExpectSamePoints(doc, content, 0.0);
}

TEST(C3dStorage, MipsFloatReadsTheSamePoints) {
  const C3dContent content = ViconContent();
  const C3dDocument doc = ParseC3d(C3dWriter(true, -0.01).Write(content), "mips_float.c3d");
  EXPECT_EQ(doc.processor_type, 86);
  EXPECT_DOUBLE_EQ(doc.frame_rate_hz, content.rate_hz);
  ExpectSamePoints(doc, content, 0.0);
}

// Integer storage: coordinate = int16 x POINT:SCALE, so a scale of 0.1 mm covers +-3.2 m and
// quantises to half a step.
constexpr double kIntegerScaleMm = 0.1;

TEST(C3dStorage, IntelIntegerReadsTheSamePointsWithinHalfAScaleStep) {
  const C3dContent content = ViconContent();
  const C3dDocument doc = ParseC3d(C3dWriter(false, kIntegerScaleMm).Write(content), "intel_int.c3d");
  EXPECT_GT(doc.point_scale, 0.0);
  ExpectSamePoints(doc, content, kIntegerScaleMm / 2 + 1e-9);
}

TEST(C3dStorage, MipsIntegerReadsTheSamePointsAndConvertsToMetres) {
  const C3dContent content = ViconContent();
  const std::string bytes = C3dWriter(true, kIntegerScaleMm).Write(content);
  const C3dDocument doc = ParseC3d(bytes, "mips_int.c3d");
  EXPECT_EQ(doc.processor_type, 86);
  ExpectSamePoints(doc, content, kIntegerScaleMm / 2 + 1e-9);
  // Same motion as the Intel float original, in metres with Z up turned to Y up.
  const Motion original = C3dToMotion(ParseC3d(ReadData("c3d/Vicon_10frames.c3d"), "v.c3d"), "v.c3d");
  const Motion mips = C3dToMotion(doc, "mips_int.c3d");
  ASSERT_EQ(mips.num_frames(), original.num_frames());
  for (int f = 0; f < mips.num_frames(); ++f)
    for (int j = 0; j < mips.num_joints(); ++j) {
      const bool invalid_in_file = !content.frames[f].col(j).allFinite();
      ASSERT_EQ(mips.is_missing(f, j), invalid_in_file || original.is_missing(f, j));
      if (!mips.is_missing(f, j)) {
        EXPECT_LE((mips.position(f, j) - original.position(f, j)).cwiseAbs().maxCoeff(),
                  kIntegerScaleMm / 2 * 0.001 + 1e-12);
      }
    }
}

TEST(C3dStorage, RepeatedLabelsIgnoringCaseBecomeUniqueJointNames) {
  // Joint names are unique ignoring case, so "lasi" after "LASI" must be renamed too, or
  // the layout would refuse the file.
  C3dContent content;
  content.labels = {"LASI", "lasi", "LASI", "RASI"};
  content.frames = {Eigen::Matrix3Xd::Constant(3, 4, 100.0)};
  const C3dDocument doc = ParseC3d(C3dWriter(false, -1.0).Write(content), "labels.c3d");
  EXPECT_EQ(doc.labels, (std::vector<std::string>{"LASI", "lasi_2", "LASI_3", "RASI"}));
  const Motion m = C3dToMotion(doc, "labels.c3d");
  EXPECT_EQ(m.num_joints(), 4);
  EXPECT_EQ(m.layout().joint_name(1), "lasi_2");
}

}  // namespace
}  // namespace kinemo::io
