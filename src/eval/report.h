// The evaluation report: report.md from report.json's content, and the cairo PNG plots
// (class histograms, ground truth vs generated render grid, attribute histograms).
// Torch-free; the pipeline (evaluate.h) fills the inputs. Every function returns bytes;
// the caller writes them atomically.
#pragma once

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "render/render.h"

namespace cofs {

// A named series of values (a histogram, or raw samples for a histogram panel).
struct PlotSeries {
  std::string name;
  std::vector<double> values;
};

// Grouped bars: one group per class, one bar per series (normalised frequencies).
std::string plot_class_histograms_png(const std::vector<std::string>& classes,
                                      const std::vector<PlotSeries>& series);

// A grid of renders: columns[c][r] is the image of row r in column c (null = empty cell).
std::string plot_render_grid_png(const std::vector<std::string>& column_names,
                                 const std::vector<std::vector<const Image*>>& columns,
                                 const std::vector<std::string>& row_names);

// Histogram panels (each a set of sample series binned on a shared range), drawn as
// outlines of normalised densities, `cols` panels per row.
struct HistogramPanel {
  std::string title;
  std::vector<PlotSeries> series;  // raw samples
};
std::string plot_histogram_panels_png(const std::vector<HistogramPanel>& panels, int bins = 30,
                                      int cols = 4);

// report.md from the report JSON (the structure evaluate.cpp writes).
std::string format_report_markdown(const nlohmann::json& report);

}  // namespace cofs
