#include "kinemo/core/svg_plot.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "kinemo/core/error.h"

namespace kinemo {
namespace {

// Wong 2011 palette (black first is reserved for axes, so it starts at orange).
constexpr const char* kPalette[] = {"#E69F00", "#56B4E9", "#009E73", "#D55E00",
                                    "#0072B2", "#CC79A7", "#F0E442", "#000000"};
constexpr int kMarginLeft = 70, kMarginRight = 170, kMarginTop = 36, kMarginBottom = 48;
constexpr int kTargetTicks = 6;

// "Nice" tick step (1, 2 or 5 times a power of ten) for a span (Heckbert 1990, "Nice
// numbers for graph labels", Graphics Gems).
double NiceStep(double span) {
  const double raw = span / kTargetTicks;
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  const double fraction = raw / magnitude;
  const double nice = fraction < 1.5 ? 1.0 : fraction < 3.0 ? 2.0 : fraction < 7.0 ? 5.0 : 10.0;
  return nice * magnitude;
}

bool Usable(double y, bool log_y) { return std::isfinite(y) && (!log_y || y > 0.0); }

}  // namespace

std::string EscapeXml(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&apos;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string RenderLinePlotSvg(const std::vector<PlotSeries>& series,
                              const LinePlotOptions& options) {
  if (options.width_px <= kMarginLeft + kMarginRight || options.height_px <= kMarginTop + kMarginBottom)
    throw InvalidArgument(fmt::format("RenderLinePlotSvg: plot size {}x{} px is too small",
                                      options.width_px, options.height_px));
  double x_low = std::numeric_limits<double>::infinity(), x_high = -x_low;
  double y_low = x_low, y_high = -x_low;
  for (const PlotSeries& s : series) {
    if (s.x.size() != s.y.size())
      throw InvalidArgument(fmt::format("RenderLinePlotSvg: series '{}' has {} x and {} y values",
                                        s.label, s.x.size(), s.y.size()));
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !Usable(s.y[i], options.log_y)) continue;
      x_low = std::min(x_low, s.x[i]);
      x_high = std::max(x_high, s.x[i]);
      const double y = options.log_y ? std::log10(s.y[i]) : s.y[i];
      y_low = std::min(y_low, y);
      y_high = std::max(y_high, y);
    }
  }
  if (!std::isfinite(x_low)) x_low = 0.0, x_high = 1.0, y_low = 0.0, y_high = 1.0;
  if (std::isfinite(options.x_min)) x_low = options.x_min;
  if (std::isfinite(options.x_max)) x_high = options.x_max;
  if (std::isfinite(options.y_min)) y_low = options.log_y ? std::log10(options.y_min) : options.y_min;
  if (std::isfinite(options.y_max)) y_high = options.log_y ? std::log10(options.y_max) : options.y_max;
  if (x_high <= x_low) x_high = x_low + 1.0;
  if (y_high <= y_low) y_high = y_low + 1.0;
  if (options.log_y) {
    y_low = std::floor(y_low);
    y_high = std::ceil(y_high);
    if (y_high <= y_low) y_high = y_low + 1.0;
  }

  const double plot_w = options.width_px - kMarginLeft - kMarginRight;
  const double plot_h = options.height_px - kMarginTop - kMarginBottom;
  auto px = [&](double x) { return kMarginLeft + (x - x_low) / (x_high - x_low) * plot_w; };
  auto py = [&](double y) { return kMarginTop + (1.0 - (y - y_low) / (y_high - y_low)) * plot_h; };

  std::string svg = fmt::format(
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{0}\" height=\"{1}\" "
      "viewBox=\"0 0 {0} {1}\" font-family=\"sans-serif\" font-size=\"12\">\n"
      "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n",
      options.width_px, options.height_px);
  svg += fmt::format("<text x=\"{}\" y=\"20\" font-size=\"14\" font-weight=\"bold\">{}</text>\n",
                     kMarginLeft, EscapeXml(options.title));
  // Grid and ticks.
  const double x_step = NiceStep(x_high - x_low);
  for (double t = std::ceil(x_low / x_step) * x_step; t <= x_high + 1e-9 * x_step; t += x_step) {
    svg += fmt::format(
        "<line x1=\"{0:.1f}\" y1=\"{1}\" x2=\"{0:.1f}\" y2=\"{2:.1f}\" stroke=\"#ddd\"/>"
        "<text x=\"{0:.1f}\" y=\"{3:.1f}\" text-anchor=\"middle\">{4:g}</text>\n",
        px(t), kMarginTop, kMarginTop + plot_h, kMarginTop + plot_h + 16, t);
  }
  const double y_step = options.log_y ? std::max(1.0, std::ceil((y_high - y_low) / 8.0))
                                      : NiceStep(y_high - y_low);
  for (double t = std::ceil(y_low / y_step) * y_step; t <= y_high + 1e-9 * y_step; t += y_step) {
    const std::string label = options.log_y ? fmt::format("1e{:g}", t) : fmt::format("{:g}", t);
    svg += fmt::format(
        "<line x1=\"{0}\" y1=\"{1:.1f}\" x2=\"{2:.1f}\" y2=\"{1:.1f}\" stroke=\"#ddd\"/>"
        "<text x=\"{3}\" y=\"{4:.1f}\" text-anchor=\"end\">{5}</text>\n",
        kMarginLeft, py(t), kMarginLeft + plot_w, kMarginLeft - 6, py(t) + 4, label);
  }
  svg += fmt::format(
      "<rect x=\"{}\" y=\"{}\" width=\"{:.1f}\" height=\"{:.1f}\" fill=\"none\" stroke=\"black\"/>\n",
      kMarginLeft, kMarginTop, plot_w, plot_h);
  svg += fmt::format("<text x=\"{:.1f}\" y=\"{}\" text-anchor=\"middle\">{}</text>\n",
                     kMarginLeft + plot_w / 2, options.height_px - 10, EscapeXml(options.x_label));
  svg += fmt::format(
      "<text transform=\"translate(16 {:.1f}) rotate(-90)\" text-anchor=\"middle\">{}</text>\n",
      kMarginTop + plot_h / 2, EscapeXml(options.y_label));
  // Series, clipped to the plot area.
  svg += fmt::format(
      "<clipPath id=\"plot-area\"><rect x=\"{}\" y=\"{}\" width=\"{:.1f}\" height=\"{:.1f}\"/>"
      "</clipPath>\n",
      kMarginLeft, kMarginTop, plot_w, plot_h);
  for (std::size_t k = 0; k < series.size(); ++k) {
    const PlotSeries& s = series[k];
    const std::string color =
        s.color.empty() ? kPalette[k % (sizeof kPalette / sizeof kPalette[0])] : s.color;
    std::string points;
    auto flush = [&] {
      if (points.empty()) return;
      svg += fmt::format(
          "<polyline clip-path=\"url(#plot-area)\" fill=\"none\" stroke=\"{}\" "
          "stroke-width=\"2\"{} points=\"{}\"/>\n",
          EscapeXml(color), s.dashed ? " stroke-dasharray=\"6 4\"" : "", points);
      points.clear();
    };
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !Usable(s.y[i], options.log_y)) {
        flush();
        continue;
      }
      const double y = options.log_y ? std::log10(s.y[i]) : s.y[i];
      points += fmt::format("{:.1f},{:.1f} ", px(s.x[i]), py(y));
    }
    flush();
    const double legend_y = kMarginTop + 14 + 18.0 * k;
    svg += fmt::format(
        "<line x1=\"{0:.1f}\" y1=\"{1:.1f}\" x2=\"{2:.1f}\" y2=\"{1:.1f}\" stroke=\"{3}\" "
        "stroke-width=\"2\"{4}/><text x=\"{5:.1f}\" y=\"{6:.1f}\">{7}</text>\n",
        kMarginLeft + plot_w + 10, legend_y, kMarginLeft + plot_w + 34, EscapeXml(color),
        s.dashed ? " stroke-dasharray=\"6 4\"" : "", kMarginLeft + plot_w + 40, legend_y + 4,
        EscapeXml(s.label));
  }
  svg += "</svg>\n";
  return svg;
}

}  // namespace kinemo
