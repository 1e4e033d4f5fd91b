#include "kinemo/io/bvh.h"

#include <cmath>
#include <numbers>

#include <Eigen/Geometry>
#include <Eigen/SVD>

#include "io_internal.h"
#include "kinemo/io/text.h"

namespace kinemo::io {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;
constexpr double kRadToDeg = 180.0 / std::numbers::pi;
// Limits that keep hostile files from exhausting memory; real skeletons have < 200 joints.
constexpr int kMaxBvhJoints = 10000;
constexpr int kMaxBvhChannelsPerJoint = 6;
// Nesting bound (the parser recurses per level); a human chain is < 30 deep.
constexpr int kMaxBvhDepth = 256;
// Channel values beyond this (file units or degrees) are corrupt, not motion.
constexpr double kMaxBvhChannelValue = 1e9;

constexpr BvhChannel kAllChannels[] = {BvhChannel::kXposition, BvhChannel::kYposition,
                                       BvhChannel::kZposition, BvhChannel::kXrotation,
                                       BvhChannel::kYrotation, BvhChannel::kZrotation};

bool IsPosition(BvhChannel c) {
  return c == BvhChannel::kXposition || c == BvhChannel::kYposition || c == BvhChannel::kZposition;
}
int Axis(BvhChannel c) {
  switch (c) {
    case BvhChannel::kXposition:
    case BvhChannel::kXrotation: return 0;
    case BvhChannel::kYposition:
    case BvhChannel::kYrotation: return 1;
    default: return 2;
  }
}

struct Token {
  std::string_view text;
  std::int64_t line;
};

class TokenStream {
 public:
  TokenStream(const std::vector<std::string_view>& lines, std::size_t first_line,
              std::size_t end_line, const std::string& source)
      : source_(source) {
    for (std::size_t i = first_line; i < end_line; ++i)
      for (auto f : SplitFields(lines[i], " \t", true))
        tokens_.push_back({f, static_cast<std::int64_t>(i + 1)});
    last_line_ = static_cast<std::int64_t>(end_line);
  }
  bool done() const { return pos_ >= tokens_.size(); }
  const Token& Peek() const {
    if (done()) Fail(last_line_, "unexpected end of the HIERARCHY section");
    return tokens_[pos_];
  }
  Token Next() {
    const Token& t = Peek();
    ++pos_;
    return t;
  }
  void Expect(std::string_view word) {
    const Token t = Next();
    if (t.text != word) Fail(t.line, fmt::format("expected '{}', found '{}'", word, t.text));
  }
  double Number() {
    const Token t = Next();
    double v = 0.0;
    if (!ParseDouble(t.text, &v, false))
      Fail(t.line, fmt::format("expected a finite number, found '{}'", t.text));
    return v;
  }
  [[noreturn]] void Fail(std::int64_t line, const std::string& what) const {
    throw ParseError(source_, {line, -1}, what);
  }

 private:
  std::vector<Token> tokens_;
  std::size_t pos_ = 0;
  std::int64_t last_line_ = 0;
  const std::string& source_;
};

std::string UniqueName(const std::vector<BvhJoint>& joints, const std::string& base) {
  auto taken = [&](const std::string& n) {
    for (const auto& j : joints)
      if (j.name == n) return true;
    return false;
  };
  if (!taken(base)) return base;
  for (int k = 2;; ++k)
    if (!taken(base + std::to_string(k))) return base + std::to_string(k);
}

// Parses "ROOT|JOINT name { ... }" or "End Site { ... }" after its keyword.
void ParseNode(TokenStream& ts, BvhDocument* doc, int parent, bool end_site, std::int64_t line,
               int depth) {
  if (static_cast<int>(doc->joints.size()) >= kMaxBvhJoints)
    ts.Fail(line, fmt::format("more than {} joints", kMaxBvhJoints));
  if (depth > kMaxBvhDepth) ts.Fail(line, fmt::format("joints nested deeper than {}", kMaxBvhDepth));
  BvhJoint joint;
  joint.parent = parent;
  joint.is_end_site = end_site;
  if (end_site) {
    ts.Expect("Site");
    joint.name = UniqueName(doc->joints, doc->joints[parent].name + "_end");
  } else {
    std::string name;
    while (!ts.done() && ts.Peek().text != "{") {
      if (!name.empty()) name += ' ';
      name += std::string(ts.Next().text);
    }
    if (name.empty()) ts.Fail(line, "joint without a name");
    for (const auto& j : doc->joints)
      if (j.name == name) ts.Fail(line, fmt::format("joint name '{}' appears twice", name));
    joint.name = name;
  }
  ts.Expect("{");
  ts.Expect("OFFSET");
  for (int a = 0; a < 3; ++a) joint.offset[a] = ts.Number();
  const int index = static_cast<int>(doc->joints.size());
  if (!end_site) {
    const Token t = ts.Next();
    if (t.text != "CHANNELS") ts.Fail(t.line, fmt::format("expected 'CHANNELS', found '{}'", t.text));
    const double count = ts.Number();
    if (count != std::floor(count) || count < 0 || count > kMaxBvhChannelsPerJoint)
      ts.Fail(t.line, fmt::format("channel count {} is not an integer in [0, {}]", count,
                                  kMaxBvhChannelsPerJoint));
    for (int c = 0; c < static_cast<int>(count); ++c) {
      const Token ct = ts.Next();
      bool found = false;
      for (BvhChannel ch : kAllChannels)
        if (ct.text == ToString(ch)) {
          for (BvhChannel seen : joint.channels)
            if (seen == ch) ts.Fail(ct.line, fmt::format("channel '{}' repeated", ct.text));
          joint.channels.push_back(ch);
          found = true;
        }
      if (!found)
        ts.Fail(ct.line, fmt::format("unknown channel '{}' (expected X/Y/Z position/rotation)", ct.text));
    }
  }
  doc->joints.push_back(std::move(joint));
  while (true) {
    const Token t = ts.Next();
    if (t.text == "}") break;
    if (end_site) ts.Fail(t.line, fmt::format("expected '}}' closing End Site, found '{}'", t.text));
    if (t.text == "JOINT") ParseNode(ts, doc, index, false, t.line, depth + 1);
    else if (t.text == "End") ParseNode(ts, doc, index, true, t.line, depth + 1);
    else ts.Fail(t.line, fmt::format("expected 'JOINT', 'End Site' or '}}', found '{}'", t.text));
  }
}

Eigen::Matrix3d AxisRotation(int axis, double degrees) {
  return Eigen::AngleAxisd(degrees * kDegToRad, Eigen::Vector3d::Unit(axis)).toRotationMatrix();
}

// R = Rz(a) * Ry(b) * Rx(c) -> (a, b, c) in degrees.
Eigen::Vector3d ZyxEulerDegrees(const Eigen::Matrix3d& r) {
  const double b = std::asin(std::clamp(-r(2, 0), -1.0, 1.0));
  double a, c;
  if (std::abs(r(2, 0)) < 1.0 - 1e-12) {
    a = std::atan2(r(1, 0), r(0, 0));
    c = std::atan2(r(2, 1), r(2, 2));
  } else {  // gimbal lock: only a - c (or a + c) is defined; put it all in a
    a = std::atan2(-r(0, 1), r(1, 1));
    c = 0.0;
  }
  return Eigen::Vector3d(a, b, c) * kRadToDeg;
}

double Unwrap(double degrees, double previous) {
  return degrees + 360.0 * std::round((previous - degrees) / 360.0);
}

}  // namespace

std::string_view ToString(BvhChannel channel) {
  switch (channel) {
    case BvhChannel::kXposition: return "Xposition";
    case BvhChannel::kYposition: return "Yposition";
    case BvhChannel::kZposition: return "Zposition";
    case BvhChannel::kXrotation: return "Xrotation";
    case BvhChannel::kYrotation: return "Yrotation";
    case BvhChannel::kZrotation: return "Zrotation";
  }
  return "";
}

int BvhDocument::num_channels() const {
  int n = 0;
  for (const auto& j : joints) n += static_cast<int>(j.channels.size());
  return n;
}

int BvhDocument::channel_offset(int joint) const {
  KINEMO_CHECK(joint >= 0 && joint < static_cast<int>(joints.size()));
  int n = 0;
  for (int j = 0; j < joint; ++j) n += static_cast<int>(joints[j].channels.size());
  return n;
}

void BvhDocument::Validate() const {
  if (joints.empty()) throw InvalidArgument("BVH document: no joints");
  if (joints[0].parent != -1 || joints[0].is_end_site)
    throw InvalidArgument("BVH document: joint 0 must be the root (parent -1, not an end site)");
  for (std::size_t j = 1; j < joints.size(); ++j) {
    const auto& joint = joints[j];
    if (joint.parent < 0 || joint.parent >= static_cast<int>(j))
      throw InvalidArgument(fmt::format(
          "BVH document: joint {} '{}' must have a parent listed before it", j, joint.name));
    if (joints[joint.parent].is_end_site)
      throw InvalidArgument(fmt::format("BVH document: joint '{}' has an end site as parent", joint.name));
    if (joint.is_end_site && !joint.channels.empty())
      throw InvalidArgument(fmt::format("BVH document: end site '{}' has channels", joint.name));
  }
  for (const auto& joint : joints) {
    if (joint.name.empty() || joint.name.find_first_of(" \t\r\n{}") != std::string::npos)
      if (!joint.is_end_site)
        throw InvalidArgument(fmt::format("BVH document: joint name '{}' is empty or has spaces or braces",
                                          joint.name));
    if (!joint.offset.allFinite())
      throw InvalidArgument(fmt::format("BVH document: joint '{}' has a non-finite offset", joint.name));
  }
  // Depth-first order: a joint's subtree is contiguous, which is what the nested text
  // encodes. Check that every joint's parent is on the current root path.
  std::vector<int> path;
  for (int j = 0; j < static_cast<int>(joints.size()); ++j) {
    while (!path.empty() && path.back() != joints[j].parent) path.pop_back();
    if (j > 0 && path.empty())
      throw InvalidArgument(fmt::format("BVH document: joints are not in depth-first order at '{}'",
                                        joints[j].name));
    path.push_back(j);
  }
  if (values.rows() > 0 && values.cols() != num_channels())
    throw InvalidArgument(fmt::format("BVH document: {} value columns for {} channels", values.cols(),
                                      num_channels()));
  if (!values.allFinite()) throw InvalidArgument("BVH document: non-finite channel values");
  if (!(frame_time_s > 0.0) || !std::isfinite(frame_time_s))
    throw InvalidArgument("BVH document: frame time must be > 0");
}

BvhDocument ParseBvh(std::string_view text, const std::string& source_name) {
  const auto lines = SplitLines(text);
  std::size_t motion_line = lines.size();
  for (std::size_t i = 0; i < lines.size(); ++i)
    if (Trim(lines[i]) == "MOTION") {
      motion_line = i;
      break;
    }
  std::size_t first = 0;
  while (first < lines.size() && Trim(lines[first]).empty()) ++first;
  if (first >= lines.size() || Trim(lines[first]) != "HIERARCHY")
    throw ParseError(source_name, {static_cast<std::int64_t>(first + 1), -1},
                     "expected 'HIERARCHY' (not a BVH file)");
  if (motion_line == lines.size())
    throw ParseError(source_name, {static_cast<std::int64_t>(lines.size()), -1},
                     "no 'MOTION' section (truncated file?)");
  BvhDocument doc;
  TokenStream ts(lines, first + 1, motion_line, source_name);
  const Token root = ts.Next();
  if (root.text != "ROOT") ts.Fail(root.line, fmt::format("expected 'ROOT', found '{}'", root.text));
  ParseNode(ts, &doc, -1, false, root.line, 0);
  if (!ts.done())
    ts.Fail(ts.Peek().line, fmt::format("unexpected '{}' after the root's closing brace "
                                        "(only one ROOT is supported)", ts.Peek().text));
  // MOTION / Frames: N / Frame Time: t / N lines of values.
  std::size_t li = motion_line + 1;
  auto next_content_line = [&]() -> std::string_view {
    while (li < lines.size() && Trim(lines[li]).empty()) ++li;
    if (li >= lines.size())
      throw ParseError(source_name, {static_cast<std::int64_t>(lines.size()), -1},
                       "unexpected end of file in the MOTION header");
    return Trim(lines[li++]);
  };
  auto header_value = [&](std::string_view key) {
    const std::string_view line = next_content_line();
    const auto line_no = static_cast<std::int64_t>(li);
    if (!line.starts_with(key))
      throw ParseError(source_name, {line_no, -1}, fmt::format("expected '{}'", key));
    double v = 0.0;
    if (!ParseDouble(line.substr(key.size()), &v, false))
      throw ParseError(source_name, {line_no, -1},
                       fmt::format("'{}' must be followed by a finite number", key));
    return std::make_pair(v, line_no);
  };
  const auto [frames, frames_line] = header_value("Frames:");
  if (frames < 0 || frames != std::floor(frames) || frames > 1e8)
    throw ParseError(source_name, {frames_line, -1},
                     fmt::format("frame count {} is not an integer in [0, 1e8]", frames));
  const auto [frame_time, time_line] = header_value("Frame Time:");
  if (!(frame_time > 0.0))
    throw ParseError(source_name, {time_line, -1}, fmt::format("frame time {} must be > 0", frame_time));
  doc.frame_time_s = frame_time;
  const int channels = doc.num_channels();
  const auto expected_frames = static_cast<std::int64_t>(frames);
  // Never allocate more rows than there are lines left: a hostile header cannot make us
  // reserve memory the file does not back.
  const auto lines_left = static_cast<std::int64_t>(lines.size() - li);
  if (expected_frames > lines_left)
    throw ParseError(source_name, {frames_line, -1},
                     fmt::format("header says {} frames but only {} lines follow (truncated file?)",
                                 expected_frames, lines_left));
  // Rows are stored as they are validated, so memory follows the file's content, never
  // the header's claims.
  std::vector<double> rows;
  std::int64_t f = 0;
  for (; li < lines.size(); ++li) {
    if (Trim(lines[li]).empty()) continue;
    const auto line_no = static_cast<std::int64_t>(li + 1);
    if (f >= expected_frames)
      throw ParseError(source_name, {line_no, -1},
                       fmt::format("more frame lines than the {} the header says", expected_frames));
    const auto fields = SplitFields(lines[li], " \t", true);
    if (static_cast<int>(fields.size()) != channels)
      throw ParseError(source_name, {line_no, -1},
                       fmt::format("{} values, the hierarchy has {} channels", fields.size(), channels));
    for (int c = 0; c < channels; ++c) {
      double v = 0.0;
      if (!ParseDouble(fields[c], &v, false) || std::abs(v) > kMaxBvhChannelValue)
        throw ParseError(source_name, {line_no, -1},
                         fmt::format("value {} '{}' is not a finite number within +-{:g}", c + 1,
                                     Trim(fields[c]), kMaxBvhChannelValue));
      rows.push_back(v);
    }
    ++f;
  }
  if (f != expected_frames)
    throw ParseError(source_name, {static_cast<std::int64_t>(lines.size()), -1},
                     fmt::format("header says {} frames, file has {} (truncated file?)",
                                 expected_frames, f));
  doc.values = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      rows.data(), static_cast<Eigen::Index>(f), channels);
  return doc;
}

std::string FormatBvh(const BvhDocument& doc, int precision) {
  doc.Validate();
  std::string out = "HIERARCHY\n";
  const auto num = [precision](double v) { return fmt::format("{:.{}g}", v == 0.0 ? 0.0 : v, precision); };
  std::vector<int> open;  // stack of joints whose brace is open
  auto close_until = [&](int parent) {
    while (!open.empty() && open.back() != parent) {
      open.pop_back();
      out += std::string(open.size(), '\t') + "}\n";
    }
  };
  for (int j = 0; j < static_cast<int>(doc.joints.size()); ++j) {
    const auto& joint = doc.joints[j];
    close_until(joint.parent);
    const std::string indent(open.size(), '\t');
    if (joint.parent < 0) out += "ROOT " + joint.name + "\n";
    else if (joint.is_end_site) out += indent + "End Site\n";
    else out += indent + "JOINT " + joint.name + "\n";
    out += indent + "{\n";
    out += fmt::format("{}\tOFFSET {} {} {}\n", indent, num(joint.offset.x()), num(joint.offset.y()),
                       num(joint.offset.z()));
    if (!joint.is_end_site) {
      out += fmt::format("{}\tCHANNELS {}", indent, joint.channels.size());
      for (auto c : joint.channels) out += fmt::format(" {}", ToString(c));
      out += "\n";
    }
    open.push_back(j);
  }
  close_until(-1);
  out += fmt::format("MOTION\nFrames: {}\nFrame Time: {:.{}g}\n", doc.num_frames(), doc.frame_time_s, 12);
  for (int f = 0; f < doc.num_frames(); ++f) {
    for (int c = 0; c < doc.values.cols(); ++c) {
      if (c) out += ' ';
      out += num(doc.values(f, c));
    }
    out += '\n';
  }
  return out;
}

BvhDocument ReadBvh(const std::filesystem::path& path) { return ParseBvh(ReadFileBytes(path), path.string()); }

void WriteBvh(const BvhDocument& document, const std::filesystem::path& path, int precision) {
  WriteFileBytes(path, FormatBvh(document, precision));
}

void ForwardKinematics(const BvhDocument& doc, int frame, Eigen::Matrix3Xd* positions,
                       std::vector<Eigen::Matrix3d>* world_rotations) {
  KINEMO_CHECK(frame >= 0 && frame < doc.num_frames());
  const int n = static_cast<int>(doc.joints.size());
  positions->resize(3, n);
  world_rotations->resize(n);
  int column = 0;
  for (int j = 0; j < n; ++j) {
    const auto& joint = doc.joints[j];
    Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
    Eigen::Vector3d t = joint.offset;
    for (BvhChannel c : joint.channels) {
      const double v = doc.values(frame, column++);
      if (IsPosition(c)) t += r * (v * Eigen::Vector3d::Unit(Axis(c)));
      else r = r * AxisRotation(Axis(c), v);
    }
    if (joint.parent < 0) {
      (*world_rotations)[j] = r;
      positions->col(j) = t;
    } else {
      const Eigen::Matrix3d& parent_r = (*world_rotations)[joint.parent];
      (*world_rotations)[j] = parent_r * r;
      positions->col(j) = positions->col(joint.parent) + parent_r * t;
    }
  }
}

Eigen::Matrix3Xd ForwardKinematics(const BvhDocument& document, int frame) {
  Eigen::Matrix3Xd positions;
  std::vector<Eigen::Matrix3d> rotations;
  ForwardKinematics(document, frame, &positions, &rotations);
  return positions;
}

double GuessBvhScaleToMetres(const BvhDocument& document, std::string* unit_name) {
  BvhDocument rest = document;
  rest.values = Eigen::MatrixXd::Zero(1, document.num_channels());
  const Eigen::Matrix3Xd p = ForwardKinematics(rest, 0);
  const double extent = (p.rowwise().maxCoeff() - p.rowwise().minCoeff()).maxCoeff();
  struct Unit {
    double lo, hi, scale;
    const char* name;
  };
  static constexpr Unit kUnits[] = {{0.5, 3.0, 1.0, "metres"},
                                    {12.0, 45.0, 0.0254 / 0.45, "CMU units (1/0.45 inch)"},
                                    {45.0, 130.0, 0.0254, "inches"},
                                    {130.0, 300.0, 0.01, "centimetres"},
                                    {500.0, 3000.0, 0.001, "millimetres"}};
  for (const auto& u : kUnits)
    if (extent >= u.lo && extent < u.hi) {
      if (unit_name) *unit_name = u.name;
      return u.scale;
    }
  throw InvalidArgument(fmt::format(
      "BVH rest pose spans {} units, which matches no usual unit for a human skeleton; pass the "
      "scale to metres explicitly (--unit-scale)",
      extent));
}

Motion BvhToMotion(const BvhDocument& doc, const std::string& source_name, const ReadOptions& options) {
  doc.Validate();
  std::string unit = "given by option";
  double scale = options.unit_scale_to_m;
  if (!(scale >= 0.0) || !std::isfinite(scale))
    throw InvalidArgument(fmt::format("unit scale must be a finite number >= 0, got {}", scale));
  if (scale == 0.0) {
    try {
      scale = GuessBvhScaleToMetres(doc, &unit);
    } catch (const InvalidArgument& e) {
      throw InvalidArgument(fmt::format("{}: {}", source_name, e.what()));
    }
  }
  // Joints kept: all but zero-length end sites (which add nothing but a duplicate point).
  std::vector<int> kept;           // BVH joint index per motion joint (file order)
  std::vector<int> motion_index(doc.joints.size(), -1);
  for (int j = 0; j < static_cast<int>(doc.joints.size()); ++j) {
    if (doc.joints[j].is_end_site && doc.joints[j].offset.isZero(0.0)) continue;
    motion_index[j] = static_cast<int>(kept.size());
    kept.push_back(j);
  }
  std::vector<std::string> names;
  std::vector<int> parents;
  std::vector<Eigen::Vector3d> offsets;
  for (int j : kept) {
    names.push_back(doc.joints[j].name);
    parents.push_back(doc.joints[j].parent < 0 ? -1 : motion_index[doc.joints[j].parent]);
    offsets.push_back(doc.joints[j].offset * scale);
  }
  // A registered layout with the same names and tree wins (e.g. a kinect_v2 motion written
  // as BVH by kinemo comes back as kinect_v2).
  LayoutPtr layout;
  std::vector<int> order(kept.size());  // motion joint -> index into `kept`
  for (const auto& id : RegisteredLayoutIds()) {
    LayoutPtr candidate = GetLayout(id);
    if (candidate->num_joints() != static_cast<int>(kept.size())) continue;
    bool same = true;
    for (int k = 0; k < candidate->num_joints() && same; ++k) {
      const auto found = std::find(names.begin(), names.end(), candidate->joint_name(k));
      if (found == names.end()) {
        same = false;
        break;
      }
      order[k] = static_cast<int>(found - names.begin());
    }
    for (int k = 0; k < candidate->num_joints() && same; ++k) {
      const int p = candidate->parent(k);
      const int file_parent = parents[order[k]];
      same = (p < 0 && file_parent < 0) || (p >= 0 && file_parent == order[p]);
    }
    if (same) {
      layout = candidate;
      break;
    }
  }
  if (options.layout) {
    if (layout && options.layout->id() == layout->id()) {
      // fine
    } else if (options.layout->joint_names() == names && options.layout->parents() == parents) {
      layout = options.layout;
      for (std::size_t k = 0; k < order.size(); ++k) order[k] = static_cast<int>(k);
    } else {
      throw InvalidArgument(fmt::format("{}: the BVH hierarchy does not match layout '{}'", source_name,
                                        options.layout->id()));
    }
  }
  if (!layout) {
    const std::string stem = std::filesystem::path(source_name).stem().string();
    layout = std::make_shared<const SkeletonLayout>("bvh:" + (stem.empty() ? "motion" : stem), names,
                                                    parents, std::nullopt, offsets);
    for (std::size_t k = 0; k < order.size(); ++k) order[k] = static_cast<int>(k);
  }
  internal::CheckMotionSize(doc.num_frames(), layout->num_joints(), source_name);
  const double rate = options.rate_hz > 0.0 ? options.rate_hz : 1.0 / doc.frame_time_s;
  Motion motion(layout, rate);
  motion.metadata.source_file = source_name;
  motion.metadata.source_format = "bvh";
  motion.metadata.extra["bvh_unit"] = unit;
  motion.metadata.extra["bvh_scale_to_m"] = fmt::format("{}", scale);
  motion.Reserve(doc.num_frames());
  Motion::Frame frame(3, layout->num_joints());
  Eigen::Matrix3Xd p;
  std::vector<Eigen::Matrix3d> r;
  for (int f = 0; f < doc.num_frames(); ++f) {
    ForwardKinematics(doc, f, &p, &r);
    for (int k = 0; k < layout->num_joints(); ++k) frame.col(k) = p.col(kept[order[k]]) * scale;
    motion.AppendFrame(frame);
  }
  return motion;
}

BvhDocument BvhFromMotion(const Motion& motion) {
  if (motion.empty() || motion.num_joints() == 0)
    throw InvalidArgument("cannot write an empty motion as BVH");
  const SkeletonLayout& layout = motion.layout();
  const int n = layout.num_joints();
  // Rest offsets: the first frame's bone direction where both ends are seen, scaled to
  // the mean length over the motion; the layout's own rest offsets otherwise.
  const auto stats = ComputeBoneLengthStats(motion);
  std::vector<Eigen::Vector3d> rest(n, Eigen::Vector3d::Zero());
  for (const auto& s : stats) {
    const int c = s.bone.child, p = s.bone.parent;
    bool found = false;
    for (int f = 0; f < motion.num_frames() && !found; ++f) {
      if (motion.is_missing(f, c) || motion.is_missing(f, p)) continue;
      const Eigen::Vector3d v = motion.position(f, c) - motion.position(f, p);
      if (v.norm() <= 0.0) continue;
      rest[c] = v.normalized() * s.mean_m;
      found = true;
    }
    if (!found && !layout.rest_offsets().empty()) rest[c] = layout.rest_offsets()[c];
  }
  // Depth-first joint order, as BVH nests it.
  BvhDocument doc;
  std::vector<int> bvh_of_layout(n, -1);
  std::vector<int> layout_of_bvh;
  std::vector<int> stack = {layout.root()};
  while (!stack.empty()) {
    const int j = stack.back();
    stack.pop_back();
    BvhJoint joint;
    joint.name = layout.joint_name(j);
    for (char& ch : joint.name)
      if (ch == ' ' || ch == '\t' || ch == '{' || ch == '}') ch = '_';
    joint.parent = layout.parent(j) < 0 ? -1 : bvh_of_layout[layout.parent(j)];
    joint.offset = layout.parent(j) < 0 ? Eigen::Vector3d::Zero() : rest[j];
    if (layout.parent(j) < 0)
      joint.channels = {BvhChannel::kXposition, BvhChannel::kYposition, BvhChannel::kZposition};
    joint.channels.insert(joint.channels.end(),
                          {BvhChannel::kZrotation, BvhChannel::kYrotation, BvhChannel::kXrotation});
    bvh_of_layout[j] = static_cast<int>(doc.joints.size());
    layout_of_bvh.push_back(j);
    doc.joints.push_back(joint);
    const auto& children = layout.children(j);
    if (children.empty()) {
      BvhJoint end;
      end.name = joint.name + "_end";
      end.parent = bvh_of_layout[j];
      end.is_end_site = true;
      doc.joints.push_back(end);
      layout_of_bvh.push_back(-1);
    }
    for (auto it = children.rbegin(); it != children.rend(); ++it) stack.push_back(*it);
  }
  const double rate = motion.EstimatedRateHz() > 0.0 ? motion.EstimatedRateHz() : 30.0;
  doc.frame_time_s = 1.0 / rate;
  doc.values = Eigen::MatrixXd::Zero(motion.num_frames(), doc.num_channels());
  std::vector<Eigen::Matrix3d> local(n, Eigen::Matrix3d::Identity());
  std::vector<Eigen::Matrix3d> world(n, Eigen::Matrix3d::Identity());
  Eigen::Vector3d root_position = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> previous_angles(n, Eigen::Vector3d::Zero());
  for (int f = 0; f < motion.num_frames(); ++f) {
    if (!motion.is_missing(f, layout.root())) root_position = motion.position(f, layout.root());
    for (int j : layout.topological_order()) {
      const int parent = layout.parent(j);
      const Eigen::Matrix3d parent_world = parent < 0 ? Eigen::Matrix3d::Identity() : world[parent];
      // Children whose bone is observed in this frame.
      Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
      int usable = 0;
      Eigen::Vector3d single_rest, single_observed;
      if (!motion.is_missing(f, j))
        for (int c : layout.children(j)) {
          if (motion.is_missing(f, c) || rest[c].norm() <= 0.0) continue;
          const Eigen::Vector3d v = motion.position(f, c) - motion.position(f, j);
          if (v.norm() <= 0.0) continue;
          h += rest[c].normalized() * v.normalized().transpose();
          single_rest = rest[c];
          single_observed = v;
          ++usable;
        }
      if (usable == 1) {
        // Minimal rotation relative to the parent's frame: no spurious twist.
        const Eigen::Vector3d from = parent_world * local[j] * single_rest;
        const Eigen::Matrix3d swing =
            Eigen::Quaterniond::FromTwoVectors(from, single_observed).toRotationMatrix();
        world[j] = swing * parent_world * local[j];
      } else if (usable >= 2) {
        Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
        Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
        d(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1.0 : 1.0;
        world[j] = svd.matrixV() * d * svd.matrixU().transpose();
      } else {
        world[j] = parent_world * local[j];  // keep the previous local rotation
      }
      local[j] = parent_world.transpose() * world[j];
    }
    for (int b = 0; b < static_cast<int>(doc.joints.size()); ++b) {
      const int j = layout_of_bvh[b];
      if (j < 0) continue;
      int column = doc.channel_offset(b);
      if (layout.parent(j) < 0)
        for (int a = 0; a < 3; ++a) doc.values(f, column++) = root_position[a];
      Eigen::Vector3d angles = ZyxEulerDegrees(local[j]);
      if (f > 0)
        for (int a = 0; a < 3; ++a) angles[a] = Unwrap(angles[a], previous_angles[j][a]);
      previous_angles[j] = angles;
      for (int a = 0; a < 3; ++a) doc.values(f, column++) = angles[a];
    }
  }
  return doc;
}

}  // namespace kinemo::io
