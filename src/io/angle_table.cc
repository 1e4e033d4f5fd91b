#include "kinemo/io/angle_table.h"

#include <cmath>
#include <numbers>
#include <set>

#include <fmt/format.h>

#include "kinemo/core/error.h"
#include "kinemo/io/text.h"

namespace kinemo::io {

void AngleTable::Validate() const {
  if (values_deg.rows() != num_rows() || (num_rows() > 0 && values_deg.cols() != num_columns()))
    throw InvalidArgument(fmt::format("angle table: {} x {} values for {} times and {} names",
                                      values_deg.rows(), values_deg.cols(), num_rows(), num_columns()));
  std::set<std::string> seen;
  for (const auto& n : names) {
    if (n.empty() || n.find_first_of("\t\r\n") != std::string::npos || n == "time")
      throw InvalidArgument(fmt::format("angle table: column name '{}' is empty, 'time' or has a tab", n));
    if (!seen.insert(n).second) throw InvalidArgument(fmt::format("angle table: column '{}' repeated", n));
  }
  if (name.find_first_of("\r\n") != std::string::npos)
    throw InvalidArgument("angle table: the name must be one line");
  for (int r = 0; r < num_rows(); ++r) {
    if (!std::isfinite(times_s[r])) throw InvalidArgument(fmt::format("angle table: row {} time is not finite", r));
    if (r > 0 && times_s[r] < times_s[r - 1])
      throw InvalidArgument(fmt::format("angle table: row {} time goes backwards", r));
  }
  for (int r = 0; r < values_deg.rows(); ++r)
    for (int c = 0; c < values_deg.cols(); ++c)
      if (std::isinf(values_deg(r, c)))
        throw InvalidArgument(fmt::format("angle table: row {} column '{}' is infinite", r, names[c]));
}

std::string FormatAngleTable(const AngleTable& table, AngleFileFlavour flavour, int precision) {
  table.Validate();
  std::string out = (table.name.empty() ? std::string("kinemo") : table.name) + "\n";
  if (flavour == AngleFileFlavour::kSto) out += "version=1\n";
  out += fmt::format("nRows={}\nnColumns={}\ninDegrees=yes\nendheader\ntime", table.num_rows(),
                     table.num_columns() + 1);
  for (const auto& n : table.names) out += "\t" + n;
  out += '\n';
  for (int r = 0; r < table.num_rows(); ++r) {
    out += fmt::format("{:.{}g}", table.times_s[r], 12);
    for (int c = 0; c < table.num_columns(); ++c) {
      const double v = table.values_deg(r, c);
      out += std::isnan(v) ? std::string("\tNaN") : fmt::format("\t{:.{}g}", v, precision);
    }
    out += '\n';
  }
  return out;
}

void WriteMot(const AngleTable& table, const std::filesystem::path& path) {
  WriteFileBytes(path, FormatAngleTable(table, AngleFileFlavour::kMot));
}
void WriteSto(const AngleTable& table, const std::filesystem::path& path) {
  WriteFileBytes(path, FormatAngleTable(table, AngleFileFlavour::kSto));
}

AngleTable ParseAngleTable(std::string_view text, const std::string& source_name) {
  const auto lines = SplitLines(text);
  auto fail = [&](std::size_t index, const std::string& what) {
    throw ParseError(source_name, {static_cast<std::int64_t>(index + 1), -1}, what);
  };
  AngleTable table;
  std::size_t li = 0;
  bool in_degrees = true;
  long long rows_declared = -1;
  bool found_end = false;
  for (; li < lines.size(); ++li) {
    const auto line = Trim(lines[li]);
    if (line == "endheader") {
      found_end = true;
      ++li;
      break;
    }
    if (li == 0 && line.find('=') == std::string_view::npos) {
      table.name = std::string(line);
      continue;
    }
    const auto eq = line.find('=');
    if (eq == std::string_view::npos) continue;
    const auto key = Trim(line.substr(0, eq));
    const auto value = Trim(line.substr(eq + 1));
    if (key == "inDegrees") {
      if (value != "yes" && value != "no") fail(li, "inDegrees must be yes or no");
      in_degrees = value == "yes";
    } else if (key == "nRows") {
      double v;
      if (!ParseDouble(value, &v, false) || v < 0 || v != std::floor(v)) fail(li, "nRows must be an integer >= 0");
      rows_declared = static_cast<long long>(v);
    }
  }
  if (!found_end) fail(lines.empty() ? 0 : lines.size() - 1, "no 'endheader' line (not a MOT/STO file)");
  while (li < lines.size() && Trim(lines[li]).empty()) ++li;
  if (li >= lines.size()) fail(li, "expected the column header 'time\\t<name>...'");
  const auto header = SplitFields(Trim(lines[li]), "\t", false);
  if (header.empty() || Trim(header[0]) != "time") fail(li, "the first column must be 'time'");
  for (std::size_t c = 1; c < header.size(); ++c) table.names.emplace_back(Trim(header[c]));
  ++li;
  std::vector<std::vector<double>> rows;
  for (; li < lines.size(); ++li) {
    if (Trim(lines[li]).empty()) continue;
    const auto fields = SplitFields(Trim(lines[li]), "\t ", true);
    if (fields.size() != header.size())
      fail(li, fmt::format("{} values, the header has {} columns", fields.size(), header.size()));
    auto& row = rows.emplace_back(fields.size());
    for (std::size_t c = 0; c < fields.size(); ++c) {
      if (!ParseDouble(fields[c], &row[c], true) || std::isinf(row[c]) || (c == 0 && std::isnan(row[c])))
        fail(li, fmt::format("column {} '{}' is not a number", c + 1, Trim(fields[c])));
    }
  }
  if (rows_declared >= 0 && rows_declared != static_cast<long long>(rows.size()))
    fail(lines.size() - 1, fmt::format("nRows={} but {} rows follow", rows_declared, rows.size()));
  const double to_deg = in_degrees ? 1.0 : 180.0 / std::numbers::pi;
  table.values_deg.resize(static_cast<Eigen::Index>(rows.size()), static_cast<Eigen::Index>(table.names.size()));
  for (std::size_t r = 0; r < rows.size(); ++r) {
    table.times_s.push_back(rows[r][0]);
    for (std::size_t c = 1; c < rows[r].size(); ++c)
      table.values_deg(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c - 1)) = rows[r][c] * to_deg;
  }
  try {
    table.Validate();
  } catch (const InvalidArgument& e) {
    throw ParseError(source_name, {}, e.what());
  }
  return table;
}

AngleTable ReadAngleTable(const std::filesystem::path& path) {
  return ParseAngleTable(ReadFileBytes(path), path.string());
}

}  // namespace kinemo::io
