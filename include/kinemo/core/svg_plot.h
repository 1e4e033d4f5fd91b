// A small, dependency-free SVG line plot for reports (convergence curves, angle series,
// score distributions). Hand-written SVG 1.1: opens in every browser and embeds in
// Markdown. Not a plotting library: lines and markers, linear or log10 axes, a legend.
#pragma once

#include <limits>
#include <string>
#include <vector>

namespace kinemo {

struct PlotSeries {
  std::string label;
  std::vector<double> x;
  std::vector<double> y;  // same length as x; non-finite points (and y <= 0 on a log
                          // axis) break the line instead of being drawn
  // Empty: the next colour of the built-in palette (colour-blind safe, Wong 2011,
  // "Points of view: Color blindness", Nature Methods 8:441).
  std::string color;
  bool dashed = false;
};

struct LinePlotOptions {
  std::string title;
  std::string x_label;
  std::string y_label;
  bool log_y = false;           // log10 y axis with decade ticks
  int width_px = 720;
  int height_px = 420;
  // Fixed axis ranges; NaN means "from the data".
  double x_min = std::numeric_limits<double>::quiet_NaN();
  double x_max = std::numeric_limits<double>::quiet_NaN();
  double y_min = std::numeric_limits<double>::quiet_NaN();
  double y_max = std::numeric_limits<double>::quiet_NaN();
};

// Renders the series as a complete SVG document. Throws kinemo::InvalidArgument if a
// series has x and y of different lengths or the size is not positive.
std::string RenderLinePlotSvg(const std::vector<PlotSeries>& series,
                              const LinePlotOptions& options);

// Escapes &, <, >, " and ' for SVG/XML text and attribute values.
std::string EscapeXml(const std::string& text);

}  // namespace kinemo
