#include "train/plot.h"
#include "render/cairo_util.h"

#include <cairo.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/file_io.h"

namespace cofs {

namespace {

struct Series {
  std::vector<double> x, y;
};

}  // namespace

void plot_training_log(const std::filesystem::path& log_jsonl, const std::filesystem::path& png) {
  std::ifstream in(log_jsonl);
  if (!in) throw InputError(log_jsonl.string() + ": cannot open the training log");
  Series train, val;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty()) continue;
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(line);
    } catch (const std::exception&) {
      throw InputError(log_jsonl.string() + ": line " + std::to_string(lineno) + " is not JSON");
    }
    const double step = j.value("step", 0.0);
    if (j.contains("train_loss")) {
      train.x.push_back(step);
      train.y.push_back(j["train_loss"].get<double>());
    }
    if (j.contains("val_nll")) {
      val.x.push_back(step);
      val.y.push_back(j["val_nll"].get<double>());
    }
  }
  if (train.x.empty() && val.x.empty()) throw InputError(log_jsonl.string() + ": no rows to plot");

  const int w = 900, h = 540, ml = 70, mr = 20, mt = 40, mb = 50;
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (const Series* s : {&train, &val}) {
    for (size_t i = 0; i < s->x.size(); ++i) {
      if (!std::isfinite(s->y[i])) continue;
      x0 = std::min(x0, s->x[i]);
      x1 = std::max(x1, s->x[i]);
      y0 = std::min(y0, s->y[i]);
      y1 = std::max(y1, s->y[i]);
    }
  }
  if (x1 <= x0) x1 = x0 + 1;
  if (y1 <= y0) y1 = y0 + 1;
  const double pad = 0.05 * (y1 - y0);
  y0 -= pad;
  y1 += pad;
  auto px = [&](double x) { return ml + (x - x0) / (x1 - x0) * (w - ml - mr); };
  auto py = [&](double y) { return h - mb - (y - y0) / (y1 - y0) * (h - mt - mb); };

  const CairoSurface surf = make_image_surface(CAIRO_FORMAT_RGB24, w, h, "plot");
  const CairoContext ctx = make_context(surf.get(), "plot");
  cairo_t* cr = ctx.get();
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_paint(cr);
  cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, 12);
  // Axes and grid.
  cairo_set_line_width(cr, 1);
  for (int i = 0; i <= 5; ++i) {
    const double y = y0 + (y1 - y0) * i / 5.0;
    cairo_set_source_rgb(cr, 0.9, 0.9, 0.9);
    cairo_move_to(cr, ml, py(y));
    cairo_line_to(cr, w - mr, py(y));
    cairo_stroke(cr);
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.3f", y);
    cairo_set_source_rgb(cr, 0.2, 0.2, 0.2);
    cairo_move_to(cr, 8, py(y) + 4);
    cairo_show_text(cr, buf);
    const double x = x0 + (x1 - x0) * i / 5.0;
    std::snprintf(buf, sizeof buf, "%.0f", x);
    cairo_move_to(cr, px(x) - 10, h - mb + 18);
    cairo_show_text(cr, buf);
  }
  cairo_set_source_rgb(cr, 0.2, 0.2, 0.2);
  cairo_rectangle(cr, ml, mt, w - ml - mr, h - mt - mb);
  cairo_stroke(cr);
  cairo_move_to(cr, w / 2.0 - 20, h - 12);
  cairo_show_text(cr, "step");
  cairo_move_to(cr, ml, 24);
  cairo_set_font_size(cr, 14);
  cairo_show_text(cr, "NLL per token (nats): train loss (blue), validation (orange)");
  auto draw = [&](const Series& s, double r, double g, double b, bool dots) {
    cairo_set_source_rgb(cr, r, g, b);
    cairo_set_line_width(cr, 2);
    bool first = true;
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.y[i])) continue;
      if (first) {
        cairo_move_to(cr, px(s.x[i]), py(s.y[i]));
        first = false;
      } else {
        cairo_line_to(cr, px(s.x[i]), py(s.y[i]));
      }
    }
    cairo_stroke(cr);
    if (dots) {
      for (size_t i = 0; i < s.x.size(); ++i) {
        if (!std::isfinite(s.y[i])) continue;
        cairo_arc(cr, px(s.x[i]), py(s.y[i]), 3.5, 0, 2 * M_PI);
        cairo_fill(cr);
      }
    }
  };
  draw(train, 0.12, 0.47, 0.71, false);
  draw(val, 1.0, 0.5, 0.05, true);
  write_file_atomic(png, cairo_png_bytes(surf.get(), "plot: PNG encoding failed"));
}

}  // namespace cofs
