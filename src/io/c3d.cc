#include "kinemo/io/c3d.h"

#include <algorithm>
#include <bit>
#include <cctype>
#include <cmath>
#include <cstring>
#include <unordered_set>

#include "io_internal.h"
#include "kinemo/io/text.h"

namespace kinemo::io {
namespace {

using internal::kNaN;

constexpr std::size_t kBlockBytes = 512;  // C3D's fixed block size (C3D.org user guide)
constexpr std::uint8_t kHeaderKey = 0x50;  // header byte 2: 80 identifies a C3D file
constexpr int kProcessorIntel = 84;
constexpr int kProcessorDec = 85;
constexpr int kProcessorMips = 86;
// More points than this is not a marker set (real files hold up to a few hundred); the
// bound also keeps label de-duplication and layout validation (quadratic) fast on hostile
// headers (the fuzzer found a 65535-point header that took > 10 s).
constexpr int kMaxPoints = 4096;

class Reader {
 public:
  Reader(std::string_view bytes, const std::string& source, bool big_endian)
      : bytes_(bytes), source_(source), big_endian_(big_endian) {}

  void set_big_endian(bool big) { big_endian_ = big; }
  [[noreturn]] void Fail(std::size_t offset, const std::string& what) const {
    throw ParseError(source_, {0, static_cast<std::int64_t>(offset)}, what);
  }
  void Need(std::size_t offset, std::size_t count, const char* what) const {
    if (offset > bytes_.size() || count > bytes_.size() - offset)
      Fail(offset, fmt::format("file ends (at byte {}) inside {}", bytes_.size(), what));
  }
  std::uint8_t U8(std::size_t offset) const {
    Need(offset, 1, "a byte field");
    return static_cast<std::uint8_t>(bytes_[offset]);
  }
  std::int8_t I8(std::size_t offset) const { return static_cast<std::int8_t>(U8(offset)); }
  std::uint16_t U16(std::size_t offset) const {
    Need(offset, 2, "a 16-bit field");
    const auto a = static_cast<std::uint8_t>(bytes_[offset]);
    const auto b = static_cast<std::uint8_t>(bytes_[offset + 1]);
    return big_endian_ ? static_cast<std::uint16_t>(a << 8 | b) : static_cast<std::uint16_t>(b << 8 | a);
  }
  std::int16_t I16(std::size_t offset) const { return static_cast<std::int16_t>(U16(offset)); }
  float F32(std::size_t offset) const {
    Need(offset, 4, "a float field");
    std::uint32_t u = 0;
    for (int i = 0; i < 4; ++i) {
      const auto byte = static_cast<std::uint8_t>(bytes_[offset + (big_endian_ ? i : 3 - i)]);
      u = u << 8 | byte;
    }
    return std::bit_cast<float>(u);
  }
  std::size_t size() const { return bytes_.size(); }
  std::string_view Slice(std::size_t offset, std::size_t count) const {
    Need(offset, count, "a string");
    return bytes_.substr(offset, count);
  }

 private:
  std::string_view bytes_;
  const std::string& source_;
  bool big_endian_;
};

std::string Upper(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(),
                 [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
  return out;
}

std::string TrimBlanks(std::string_view s) {
  std::string out(s);
  while (!out.empty() && (out.back() == ' ' || out.back() == '\0')) out.pop_back();
  std::size_t start = 0;
  while (start < out.size() && out[start] == ' ') ++start;
  return out.substr(start);
}

void ParseParameters(const Reader& r, std::size_t start, std::size_t end, C3dDocument* doc) {
  std::map<int, std::string> groups;
  struct Pending {
    int group;
    std::string name;
    C3dParameter parameter;
  };
  std::vector<Pending> pending;
  std::size_t pos = start + 4;
  while (pos + 2 <= end) {
    const int name_length = std::abs(static_cast<int>(r.I8(pos)));
    const int group_id = r.I8(pos + 1);
    if (name_length == 0 || group_id == 0) break;  // end of the parameter section
    const std::string name = Upper(r.Slice(pos + 2, name_length));
    const std::size_t offset_pos = pos + 2 + name_length;
    const int next = r.I16(offset_pos);
    std::size_t cursor = offset_pos + 2;
    if (group_id < 0) {
      groups[-group_id] = name;
    } else {
      C3dParameter p;
      p.data_type = r.I8(cursor);
      const int dims = r.U8(cursor + 1);
      cursor += 2;
      std::size_t count = 1;
      for (int d = 0; d < dims; ++d) {
        p.dimensions.push_back(r.U8(cursor++));
        count *= static_cast<std::size_t>(p.dimensions.back());
        // Stored data cannot exceed the file: also stops size_t overflow of the product.
        if (count > r.size()) r.Fail(cursor, fmt::format("parameter '{}': dimensions exceed the file size", name));
      }
      const int element = std::abs(p.data_type);
      if (element != 1 && element != 2 && element != 4)
        r.Fail(cursor, fmt::format("parameter '{}': data type {} is not -1, 1, 2 or 4", name, p.data_type));
      r.Need(cursor, count * element, "parameter data");
      if (p.data_type == -1) {
        const std::size_t width = dims == 0 ? 1 : static_cast<std::size_t>(p.dimensions[0]);
        const std::size_t columns = width ? count / width : 0;
        for (std::size_t c = 0; c < columns; ++c)
          p.strings.push_back(TrimBlanks(r.Slice(cursor + c * width, width)));
      } else {
        // Parameter arrays are bounded by the 255^k dimensions and the section size.
        p.numbers.reserve(count);
        for (std::size_t i = 0; i < count; ++i) {
          const std::size_t at = cursor + i * element;
          p.numbers.push_back(element == 1 ? static_cast<double>(r.I8(at))
                              : element == 2 ? static_cast<double>(r.I16(at))
                                             : static_cast<double>(r.F32(at)));
        }
      }
      pending.push_back({group_id, name, std::move(p)});
    }
    if (next <= 0) break;  // last entry
    pos = offset_pos + static_cast<std::size_t>(next);
  }
  for (auto& p : pending) {
    const auto g = groups.find(p.group);
    const std::string group = g == groups.end() ? fmt::format("GROUP{}", p.group) : g->second;
    doc->parameters[group + ":" + p.name] = std::move(p.parameter);
  }
}

const C3dParameter* Find(const C3dDocument& doc, const std::string& key) {
  const auto it = doc.parameters.find(key);
  return it == doc.parameters.end() ? nullptr : &it->second;
}

}  // namespace

C3dDocument ParseC3d(std::string_view bytes, const std::string& source_name, const ReadOptions& options) {
  if (bytes.size() < kBlockBytes)
    throw ParseError(source_name, {0, static_cast<std::int64_t>(bytes.size())},
                     fmt::format("{} bytes is shorter than the 512-byte C3D header", bytes.size()));
  Reader r(bytes, source_name, false);
  if (r.U8(1) != kHeaderKey)
    r.Fail(1, fmt::format("header key byte is {}, expected 80 (not a C3D file)", r.U8(1)));
  const int parameter_block = r.U8(0);
  if (parameter_block < 2) r.Fail(0, fmt::format("parameter block number {} must be >= 2", parameter_block));
  const std::size_t parameter_start = static_cast<std::size_t>(parameter_block - 1) * kBlockBytes;
  r.Need(parameter_start, 4, "the parameter section header");
  C3dDocument doc;
  doc.processor_type = r.U8(parameter_start + 3) ;
  if (doc.processor_type == kProcessorDec)
    r.Fail(parameter_start + 3, "processor type 85 (DEC, VAX floats) is not supported; convert the "
                                "file to Intel or MIPS byte order");
  if (doc.processor_type != kProcessorIntel && doc.processor_type != kProcessorMips)
    r.Fail(parameter_start + 3,
           fmt::format("processor type {} is not 84 (Intel), 85 (DEC) or 86 (MIPS)", doc.processor_type));
  r.set_big_endian(doc.processor_type == kProcessorMips);
  doc.num_points = r.U16(2);
  doc.analog_per_frame = r.U16(4);
  doc.first_frame = r.U16(6);
  const int last_frame = r.U16(8);
  doc.point_scale = r.F32(12);
  const int data_block = r.U16(16);
  doc.frame_rate_hz = r.F32(20);
  const int parameter_blocks = r.U8(parameter_start + 2);
  const std::size_t parameter_end =
      std::min(bytes.size(), parameter_start + static_cast<std::size_t>(std::max(parameter_blocks, 1)) * kBlockBytes);
  ParseParameters(r, parameter_start, parameter_end, &doc);

  // POINT parameters take precedence over the header's 16-bit fields where present.
  // Parameter numbers may be floats of any value: convert only what is in range.
  auto in_range = [](double v, double lo, double hi) { return std::isfinite(v) && v >= lo && v <= hi; };
  if (const auto* used = Find(doc, "POINT:USED"); used && !used->numbers.empty()) {
    double v = used->numbers[0];
    if (used->data_type == 2 && v < 0) v += 65536.0;  // an unsigned word stored as int16
    if (!in_range(v, 0, kMaxPoints)) r.Fail(0, fmt::format("POINT:USED {} is not a point count", v));
    doc.num_points = static_cast<int>(v);
  }
  if (const auto* scale = Find(doc, "POINT:SCALE"); scale && !scale->numbers.empty())
    doc.point_scale = scale->numbers[0];
  if (const auto* rate = Find(doc, "POINT:RATE"); rate && !rate->numbers.empty() && rate->numbers[0] > 0)
    doc.frame_rate_hz = rate->numbers[0];
  doc.header_frames = last_frame >= doc.first_frame ? last_frame - doc.first_frame + 1 : 0;
  if (const auto* frames = Find(doc, "POINT:FRAMES"); frames && !frames->numbers.empty()) {
    // Stored as a signed 16-bit word by most writers: values above 32767 wrap.
    double f = frames->numbers[0];
    if (frames->data_type == 2 && f < 0) f += 65536.0;
    if (in_range(f, 0, 1e9) && f > doc.header_frames) doc.header_frames = static_cast<int>(f);
  }
  if (!std::isfinite(doc.point_scale) || doc.point_scale == 0.0)
    r.Fail(12, fmt::format("point scale factor {} must be finite and non-zero", doc.point_scale));
  if (!(doc.frame_rate_hz > 0.0) || !std::isfinite(doc.frame_rate_hz))
    r.Fail(20, fmt::format("frame rate {} must be > 0", doc.frame_rate_hz));
  if (doc.num_points <= 0 || doc.num_points > kMaxPoints)
    r.Fail(2, fmt::format("{} 3D points: nothing to read as motion", doc.num_points));
  // Labels: POINT:LABELS, then LABELS2, LABELS3, ... for files with more than 255 points.
  for (int k = 1; static_cast<int>(doc.labels.size()) < doc.num_points; ++k) {
    const auto* labels = Find(doc, k == 1 ? "POINT:LABELS" : fmt::format("POINT:LABELS{}", k));
    if (!labels) break;
    for (const auto& s : labels->strings)
      if (static_cast<int>(doc.labels.size()) < doc.num_points) doc.labels.push_back(s);
  }
  for (int i = static_cast<int>(doc.labels.size()); i < doc.num_points; ++i) doc.labels.push_back("");
  // Labels become joint names, which are unique ignoring case: a repeated label gets the
  // point's number appended (until unique). A hash set keeps this linear in the points.
  std::unordered_set<std::string> taken;
  taken.reserve(doc.labels.size());
  for (int i = 0; i < doc.num_points; ++i) {
    std::string& label = doc.labels[i];
    if (label.empty()) label = fmt::format("point{}", i + 1);
    for (char& c : label)
      if (static_cast<unsigned char>(c) < 0x20) c = '_';
    while (!taken.insert(internal::AsciiLower(label)).second) label += fmt::format("_{}", i + 1);
  }
  // Data: per frame, points x (x, y, z, residual word), then the analog samples.
  // The header's data block is used; POINT:DATA_START agrees with it in conforming files.
  if (data_block < 2) r.Fail(16, fmt::format("data start block {} must be >= 2", data_block));
  const bool is_float = doc.point_scale < 0.0;
  const std::size_t word = is_float ? 4 : 2;
  const std::size_t frame_bytes =
      (static_cast<std::size_t>(doc.num_points) * 4 + static_cast<std::size_t>(doc.analog_per_frame)) * word;
  const std::size_t data_start = static_cast<std::size_t>(data_block - 1) * kBlockBytes;
  const std::size_t available =
      bytes.size() > data_start ? (bytes.size() - data_start) / frame_bytes : 0;
  std::size_t frames = static_cast<std::size_t>(doc.header_frames);
  if (available < frames) {
    if (!options.allow_truncated)
      throw ParseError(source_name, {0, static_cast<std::int64_t>(bytes.size())},
                       fmt::format("truncated: the header announces {} frames of {} bytes from byte "
                                   "{}, the file holds {} complete frames (pass allow_truncated / "
                                   "--allow-truncated to read those)",
                                   doc.header_frames, frame_bytes, data_start, available));
    frames = available;
    doc.truncated = true;
  }
  const double scale = std::abs(doc.point_scale);
  doc.points.reserve(frames);
  doc.residuals.reserve(frames);
  for (std::size_t f = 0; f < frames; ++f) {
    Eigen::Matrix3Xd p(3, doc.num_points);
    Eigen::VectorXd residual(doc.num_points);
    const std::size_t base = data_start + f * frame_bytes;
    for (int i = 0; i < doc.num_points; ++i) {
      const std::size_t at = base + static_cast<std::size_t>(i) * 4 * word;
      double v[4];
      for (int a = 0; a < 4; ++a)
        v[a] = is_float ? static_cast<double>(r.F32(at + a * word))
                        : static_cast<double>(r.I16(at + a * word)) * (a < 3 ? doc.point_scale : 1.0);
      // The 4th word: camera mask in the high byte, residual / |scale| in the low byte;
      // negative = invalid point (C3D user guide, "3D point residuals").
      const double word4 = std::isfinite(v[3]) ? v[3] : -1.0;
      const bool valid = word4 >= 0.0 && std::isfinite(v[0]) && std::isfinite(v[1]) &&
                         std::isfinite(v[2]) && !(v[0] == 0.0 && v[1] == 0.0 && v[2] == 0.0);
      if (valid) {
        p.col(i) = Eigen::Vector3d(v[0], v[1], v[2]);
        residual[i] = static_cast<double>(static_cast<int>(std::min(word4, 65535.0)) & 0xFF) * scale;
      } else {
        p.col(i).setConstant(kNaN);
        residual[i] = -1.0;
      }
    }
    doc.points.push_back(std::move(p));
    doc.residuals.push_back(std::move(residual));
  }
  return doc;
}

Motion C3dToMotion(const C3dDocument& doc, const std::string& source_name, const ReadOptions& options) {
  std::string motion_extra_y_screen;
  // Units: POINT:UNITS, millimetres when absent (the C3D default).
  double scale = 0.001;
  std::string units = "mm";
  if (const auto* u = Find(doc, "POINT:UNITS"); u && !u->strings.empty()) units = u->strings[0];
  const std::string lower_units = Upper(units);
  if (lower_units == "M") scale = 1.0;
  else if (lower_units == "CM") scale = 0.01;
  else if (lower_units == "MM" || lower_units.empty()) scale = 0.001;
  else if (options.unit_scale_to_m <= 0.0)
    throw InvalidArgument(fmt::format("{}: POINT:UNITS '{}' is not m, cm or mm; pass the scale to "
                                      "metres explicitly", source_name, units));
  if (options.unit_scale_to_m > 0.0) scale = options.unit_scale_to_m;
  // Vertical axis: +Z (the lab convention of Vicon and Qualisys) unless the caller says
  // otherwise. POINT:Y_SCREEN is a display hint, not the up axis: Qualisys.c3d says "-Z"
  // while its markers span z = 19..1455 mm (feet to head), so it is only recorded.
  std::string up = options.vertical_axis.empty() ? std::string("+Z") : Upper(options.vertical_axis);
  if (const auto* y = Find(doc, "POINT:Y_SCREEN"); y && !y->strings.empty())
    motion_extra_y_screen = y->strings[0];
  Eigen::Matrix3d to_y_up;
  if (up == "+Z") to_y_up << 1, 0, 0, 0, 0, 1, 0, -1, 0;       // (x, y, z) -> (x, z, -y)
  else if (up == "-Z") to_y_up << 1, 0, 0, 0, 0, -1, 0, 1, 0;  // (x, y, z) -> (x, -z, y)
  else if (up == "+Y") to_y_up.setIdentity();
  else if (up == "-Y") to_y_up << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  else if (up == "+X") to_y_up << 0, -1, 0, 1, 0, 0, 0, 0, 1;  // (x, y, z) -> (-y, x, z)
  else if (up == "-X") to_y_up << 0, 1, 0, -1, 0, 0, 0, 0, 1;
  else
    throw InvalidArgument(fmt::format("vertical axis '{}' is not one of +X, -X, +Y, -Y, +Z, -Z", up));

  LayoutPtr layout = options.layout;
  if (layout && layout->num_joints() != doc.num_points)
    throw InvalidArgument(fmt::format("{}: {} points, layout '{}' has {} joints", source_name,
                                      doc.num_points, layout->id(), layout->num_joints()));
  if (!layout) {
    std::vector<int> parents(doc.num_points, 0);
    parents[0] = -1;
    const std::string stem = std::filesystem::path(source_name).stem().string();
    layout = std::make_shared<const SkeletonLayout>("c3d:" + (stem.empty() ? "markers" : stem), doc.labels,
                                                    parents);
  }
  Motion motion(layout, options.rate_hz > 0.0 ? options.rate_hz : doc.frame_rate_hz);
  motion.metadata.source_file = source_name;
  motion.metadata.source_format = "c3d";
  motion.metadata.extra["c3d_first_frame"] = std::to_string(doc.first_frame);
  motion.metadata.extra["c3d_units"] = units;
  motion.metadata.extra["c3d_up_axis"] = up;
  if (!motion_extra_y_screen.empty()) motion.metadata.extra["c3d_y_screen"] = motion_extra_y_screen;
  motion.metadata.extra["markers"] = "true";  // not a kinematic tree
  if (doc.truncated)
    motion.metadata.extra["truncated"] =
        fmt::format("header announces {} frames, file holds {}", doc.header_frames, doc.points.size());
  motion.Reserve(static_cast<int>(doc.points.size()));
  for (std::size_t f = 0; f < doc.points.size(); ++f) {
    Motion::Frame frame = to_y_up * doc.points[f] * scale;
    // Float storage can hold anything; a point beyond 1000 km is garbage, not a marker.
    for (int i = 0; i < frame.cols(); ++i)
      if (frame.col(i).allFinite() &&
          frame.col(i).cwiseAbs().maxCoeff() > internal::kMaxCoordinateMagnitudeM)
        frame.col(i).setConstant(kNaN);
    motion.AppendFrame(frame);
  }
  if (motion.empty()) throw ParseError(source_name, {}, "no complete frame of point data");
  return motion;
}

}  // namespace kinemo::io
