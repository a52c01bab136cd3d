// Evaluation report: markdown and cairo plots (see report.h).
#include "eval/report.h"
#include "render/cairo_util.h"

#include <cairo.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "core/error.h"

namespace cofs {

namespace {

using Json = nlohmann::json;

// Series colours: ground truth first (dark grey), then distinct hues.
constexpr std::array<std::array<double, 3>, 8> kSeriesColors = {{{0.2, 0.2, 0.2},
                                                                 {0.84, 0.15, 0.16},
                                                                 {0.12, 0.47, 0.71},
                                                                 {0.17, 0.63, 0.17},
                                                                 {1.0, 0.5, 0.05},
                                                                 {0.58, 0.4, 0.74},
                                                                 {0.55, 0.34, 0.29},
                                                                 {0.89, 0.47, 0.76}}};

void set_color(cairo_t* cr, size_t i, double alpha = 1.0) {
  const auto& c = kSeriesColors[i % kSeriesColors.size()];
  cairo_set_source_rgba(cr, c[0], c[1], c[2], alpha);
}

// A cairo image surface and its context; png() encodes it.
struct Canvas {
  CairoSurface surf_owner;
  CairoContext cr_owner;
  cairo_surface_t* surf = nullptr;
  cairo_t* cr = nullptr;
  Canvas(int w, int h) {
    if (w < 1 || h < 1 || w > 32768 || h > 32768)
      throw InputError("plot size " + std::to_string(w) + "x" + std::to_string(h));
    surf_owner = make_image_surface(CAIRO_FORMAT_RGB24, w, h, "report");
    cr_owner = make_context(surf_owner.get(), "report");
    surf = surf_owner.get();
    cr = cr_owner.get();
    cairo_set_source_rgb(cr, 1, 1, 1);
    cairo_paint(cr);
    cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  }
  std::string png() {
    cairo_surface_flush(surf);
    return cairo_png_bytes(surf, "report: PNG encoding failed");
  }
};

void text(cairo_t* cr, double x, double y, const std::string& s, double size, double align = 0.0) {
  cairo_set_font_size(cr, size);
  cairo_text_extents_t ext;
  cairo_text_extents(cr, s.c_str(), &ext);
  cairo_move_to(cr, x - align * ext.x_advance, y);
  cairo_show_text(cr, s.c_str());
}

// A legend row of coloured squares and names at (x, y).
void legend(cairo_t* cr, double x, double y, const std::vector<std::string>& names) {
  for (size_t i = 0; i < names.size(); ++i) {
    set_color(cr, i);
    cairo_rectangle(cr, x, y - 10, 12, 12);
    cairo_fill(cr);
    cairo_set_source_rgb(cr, 0, 0, 0);
    cairo_set_font_size(cr, 13);
    cairo_text_extents_t ext;
    cairo_text_extents(cr, names[i].c_str(), &ext);
    text(cr, x + 16, y, names[i], 13);
    x += 16 + ext.x_advance + 20;
  }
}

std::string fmt(double v, int prec) {
  if (!std::isfinite(v)) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", prec, v);
  return buf;
}

std::string pct(double v) {
  return fmt(100.0 * v, 1) + "%";
}

}  // namespace

std::string plot_class_histograms_png(const std::vector<std::string>& classes,
                                      const std::vector<PlotSeries>& series) {
  const int n = std::max<int>(1, static_cast<int>(classes.size()));
  const int ns = std::max<int>(1, static_cast<int>(series.size()));
  const int group_w = std::max(24, 8 * ns + 8);
  const int ml = 60, mr = 20, mt = 50, mb = 150;
  const int w = ml + mr + 60 + n * group_w, h = 520;
  Canvas c(w, h);
  cairo_t* cr = c.cr;
  double ymax = 0;
  for (const auto& s : series) {
    for (double v : s.values) {
      if (std::isfinite(v)) ymax = std::max(ymax, v);
    }
  }
  if (ymax <= 0) ymax = 1;
  ymax *= 1.08;
  const double ph = h - mt - mb;
  auto py = [&](double v) { return mt + ph - v / ymax * ph; };
  // Axes and grid.
  cairo_set_line_width(cr, 1);
  for (int t = 0; t <= 4; ++t) {
    const double v = ymax * t / 4;
    cairo_set_source_rgb(cr, 0.88, 0.88, 0.88);
    cairo_move_to(cr, ml, py(v));
    cairo_line_to(cr, w - mr, py(v));
    cairo_stroke(cr);
    cairo_set_source_rgb(cr, 0, 0, 0);
    text(cr, ml - 6, py(v) + 4, fmt(v, 2), 11, 1.0);
  }
  const double bw = static_cast<double>(group_w - 6) / ns;
  for (int i = 0; i < static_cast<int>(classes.size()); ++i) {
    const double gx = ml + i * group_w + 3;
    for (int s = 0; s < static_cast<int>(series.size()); ++s) {
      const auto& vals = series[static_cast<size_t>(s)].values;
      const double v =
          static_cast<size_t>(i) < vals.size() && std::isfinite(vals[static_cast<size_t>(i)])
              ? vals[static_cast<size_t>(i)]
              : 0.0;
      set_color(cr, static_cast<size_t>(s));
      cairo_rectangle(cr, gx + s * bw, py(v), std::max(1.0, bw - 1), mt + ph - py(v));
      cairo_fill(cr);
    }
    cairo_save(cr);
    cairo_set_source_rgb(cr, 0, 0, 0);
    cairo_move_to(cr, gx + group_w / 2.0, mt + ph + 8);
    cairo_rotate(cr, M_PI / 3.5);
    cairo_set_font_size(cr, 11);
    cairo_show_text(cr, classes[static_cast<size_t>(i)].c_str());
    cairo_restore(cr);
  }
  cairo_set_source_rgb(cr, 0, 0, 0);
  cairo_move_to(cr, ml, mt);
  cairo_line_to(cr, ml, mt + ph);
  cairo_line_to(cr, w - mr, mt + ph);
  cairo_stroke(cr);
  text(cr, ml, 20, "class frequency (share of all objects)", 14);
  std::vector<std::string> names;
  for (const auto& s : series) names.push_back(s.name);
  legend(cr, ml, 40, names);
  return c.png();
}

std::string plot_render_grid_png(const std::vector<std::string>& column_names,
                                 const std::vector<std::vector<const Image*>>& columns,
                                 const std::vector<std::string>& row_names) {
  const int cell = 256, gap = 6, top = 28, left = 0, label_h = 16;
  const int ncol = std::max<int>(1, static_cast<int>(columns.size()));
  size_t nrow = row_names.size();
  for (const auto& c : columns) nrow = std::max(nrow, c.size());
  if (nrow == 0) nrow = 1;
  const int w = left + ncol * (cell + gap) + gap;
  const int h = top + static_cast<int>(nrow) * (cell + label_h + gap) + gap;
  Canvas c(w, h);
  cairo_t* cr = c.cr;
  for (int ci = 0; ci < static_cast<int>(columns.size()); ++ci) {
    const double x0 = left + gap + ci * (cell + gap);
    cairo_set_source_rgb(cr, 0, 0, 0);
    cairo_save(cr);
    cairo_rectangle(cr, x0, 0, cell, top);
    cairo_clip(cr);
    text(cr, x0 + cell / 2.0, 19,
         ci < static_cast<int>(column_names.size()) ? column_names[static_cast<size_t>(ci)] : "",
         14, 0.5);
    cairo_restore(cr);
    for (size_t r = 0; r < columns[static_cast<size_t>(ci)].size(); ++r) {
      const double y0 = top + static_cast<double>(r) * (cell + label_h + gap);
      if (ci == 0 && r < row_names.size()) {
        cairo_set_source_rgb(cr, 0.3, 0.3, 0.3);
        text(cr, x0, y0 + 12, row_names[r], 11);
      }
      const Image* img = columns[static_cast<size_t>(ci)][r];
      if (!img || img->width < 1 || img->height < 1 ||
          img->rgb.size() != static_cast<size_t>(img->width) * img->height * 3) {
        continue;
      }
      cairo_surface_t* s = cairo_image_surface_create(CAIRO_FORMAT_RGB24, img->width, img->height);
      cairo_surface_flush(s);
      unsigned char* data = cairo_image_surface_get_data(s);
      const int stride = cairo_image_surface_get_stride(s);
      for (int y = 0; y < img->height; ++y) {
        auto* row = reinterpret_cast<uint32_t*>(data + static_cast<size_t>(y) * stride);
        for (int x = 0; x < img->width; ++x) {
          const uint8_t* p = &img->rgb[(static_cast<size_t>(y) * img->width + x) * 3];
          row[x] = (uint32_t{p[0]} << 16) | (uint32_t{p[1]} << 8) | uint32_t{p[2]};
        }
      }
      cairo_surface_mark_dirty(s);
      cairo_save(cr);
      cairo_translate(cr, x0, y0 + label_h);
      cairo_scale(cr, static_cast<double>(cell) / img->width,
                  static_cast<double>(cell) / img->height);
      cairo_set_source_surface(cr, s, 0, 0);
      cairo_paint(cr);
      cairo_restore(cr);
      cairo_surface_destroy(s);
    }
  }
  return c.png();
}

std::string plot_histogram_panels_png(const std::vector<HistogramPanel>& panels, int bins,
                                      int cols) {
  bins = std::clamp(bins, 1, 1000);
  cols = std::max(1, cols);
  const int pw = 300, ph = 220, top = 40;
  const int npan = std::max<int>(1, static_cast<int>(panels.size()));
  const int rows = (npan + cols - 1) / cols;
  const int w = cols * pw, h = top + rows * ph;
  Canvas c(w, h);
  cairo_t* cr = c.cr;
  std::vector<std::string> names;
  if (!panels.empty()) {
    for (const auto& s : panels[0].series) names.push_back(s.name);
  }
  legend(cr, 10, 25, names);
  for (int p = 0; p < static_cast<int>(panels.size()); ++p) {
    const auto& panel = panels[static_cast<size_t>(p)];
    const double ox = (p % cols) * pw, oy = top + (p / cols) * ph;
    const double ml = 10, mr = 10, mt = 22, mb = 30;
    double lo = INFINITY, hi = -INFINITY;
    for (const auto& s : panel.series) {
      for (double v : s.values) {
        if (!std::isfinite(v)) continue;
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
    }
    cairo_set_source_rgb(cr, 0, 0, 0);
    text(cr, ox + pw / 2.0, oy + 15, panel.title, 13, 0.5);
    if (!(hi >= lo)) continue;
    if (hi - lo < 1e-9) {
      lo -= 0.5;
      hi += 0.5;
    }
    std::vector<std::vector<double>> dens;
    double dmax = 0;
    for (const auto& s : panel.series) {
      std::vector<double> d(static_cast<size_t>(bins), 0.0);
      double n = 0;
      for (double v : s.values) {
        if (!std::isfinite(v)) continue;
        const int b = std::clamp(static_cast<int>((v - lo) / (hi - lo) * bins), 0, bins - 1);
        d[static_cast<size_t>(b)] += 1;
        n += 1;
      }
      for (auto& x : d) {
        x = n > 0 ? x / n : 0;
        dmax = std::max(dmax, x);
      }
      dens.push_back(std::move(d));
    }
    if (dmax <= 0) dmax = 1;
    const double x0 = ox + ml, x1 = ox + pw - mr, y0 = oy + mt, y1 = oy + ph - mb;
    cairo_set_source_rgb(cr, 0, 0, 0);
    cairo_set_line_width(cr, 1);
    cairo_move_to(cr, x0, y1);
    cairo_line_to(cr, x1, y1);
    cairo_stroke(cr);
    text(cr, x0, y1 + 14, fmt(lo, 2), 10);
    text(cr, x1, y1 + 14, fmt(hi, 2), 10, 1.0);
    for (size_t s = 0; s < dens.size(); ++s) {
      set_color(cr, s);
      cairo_set_line_width(cr, s == 0 ? 2.0 : 1.5);
      for (int b = 0; b < bins; ++b) {
        const double bx0 = x0 + (x1 - x0) * b / bins, bx1 = x0 + (x1 - x0) * (b + 1) / bins;
        const double by = y1 - (y1 - y0) * dens[s][static_cast<size_t>(b)] / dmax;
        if (b == 0) {
          cairo_move_to(cr, bx0, y1);
        }
        cairo_line_to(cr, bx0, by);
        cairo_line_to(cr, bx1, by);
      }
      cairo_line_to(cr, x1, y1);
      cairo_stroke(cr);
    }
  }
  return c.png();
}

namespace {

// A cell "mean +- std" of a {mean, std} object, scaled; "-" for null.
std::string ms(const Json& j, int prec, double scale = 1.0) {
  if (!j.is_object() || !j.contains("mean")) return "-";
  return fmt(scale * j["mean"].get<double>(), prec) + " ± " +
         fmt(scale * j["std"].get<double>(), prec);
}

std::string num(const Json& j, const char* key, int prec, double scale = 1.0) {
  if (!j.is_object() || !j.contains(key) || !j[key].is_number()) return "-";
  return fmt(scale * j[key].get<double>(), prec);
}

std::string rate(const Json& j, const char* key) {
  if (!j.is_object() || !j.contains(key) || !j[key].is_number()) return "-";
  return pct(j[key].get<double>());
}

std::string str(const Json& j, const char* key) {
  if (!j.is_object() || !j.contains(key) || j[key].is_null()) return "-";
  if (j[key].is_string()) return j[key].get<std::string>();
  return j[key].dump();
}

// Plausibility by class, one table per system: which furniture the collisions, the objects
// out of the floor and the wrongly turned wall objects come from, and the class pairs that
// collide most ("" for reports written before these counts existed).
// "<title> a 5, b 3, ...<tail>": the ten largest counts of {name: count}, or "" when empty.
std::string top_counts(const Json& counts, const std::string& title, const std::string& tail) {
  if (counts.empty()) return "";
  std::vector<std::pair<int64_t, std::string>> top;
  for (const auto& [name, n] : counts.items()) top.emplace_back(-n.get<int64_t>(), name);
  std::sort(top.begin(), top.end());
  std::ostringstream md;
  md << title;
  for (size_t i = 0; i < std::min<size_t>(top.size(), 10); ++i)
    md << (i == 0 ? " " : ", ") << top[i].second << " " << -top[i].first;
  md << tail;
  return md.str();
}

std::string by_class_section(const Json& gt, const Json& sys) {
  std::ostringstream md;
  auto count = [](const Json& c, const char* key) { return c.value(key, int64_t{0}); };
  auto part = [](int64_t n, int64_t of) {
    if (of == 0) return std::string("-");
    return std::to_string(n) + " (" + fmt(100.0 * static_cast<double>(n) / of, 0) + "%)";
  };
  for (const auto& s : sys) {
    if (!s.contains("physical") || !s["physical"].contains("by_class")) continue;
    const Json& by = s["physical"]["by_class"];
    const Json gt_by =
        gt.contains("physical") ? gt["physical"].value("by_class", Json::object()) : Json::object();
    md << "\n## Plausibility by class: " << s["name"].get<std::string>() << "\n\n"
       << "| class | objects (ground truth) | objects | in a collision | out of the floor | "
          "back to the nearest wall (wall objects) |\n|---|---|---|---|---|---|\n";
    std::vector<std::pair<int64_t, std::string>> order;
    for (const auto& [label, c] : by.items()) order.emplace_back(-count(c, "objects"), label);
    std::sort(order.begin(), order.end());
    for (const auto& [neg, label] : order) {
      const Json& c = by[label];
      const int64_t n = -neg;
      md << "| " << label << " | "
         << (gt_by.contains(label) ? std::to_string(count(gt_by[label], "objects")) : "0") << " | "
         << n << " | " << part(count(c, "colliding"), n) << " | " << part(count(c, "outside"), n)
         << " | " << part(count(c, "facing"), count(c, "wall")) << " |\n";
    }
    md << top_counts(
        s["physical"].value("colliding_class_pairs", Json::object()),
        "\nColliding pairs, most frequent first:",
        " (" + std::to_string(s["physical"].value("colliding_pairs", int64_t{0})) + " in all).\n");
    md << top_counts(s["physical"].value("colliding_pairs_by_later_class", Json::object()),
                     "Colliding pairs by the class of the object drawn second (whose placement "
                     "failed):",
                     ".\n");
  }
  return md.str();
}

}  // namespace

std::string format_report_markdown(const Json& r) {
  std::ostringstream md;
  const Json& ds = r.at("dataset");
  const Json& sys = r.at("systems");
  const Json& gt = r.at("ground_truth");
  const Json& pr = r.at("protocol");
  md << "# cofs evaluate: " << str(ds, "room_type") << ", split " << str(ds, "split") << "\n\n";
  md << "Dataset `" << str(ds, "path") << "`: " << str(ds, "rooms_evaluated") << " of "
     << str(ds, "rooms_in_split") << " rooms evaluated";
  if (ds.value("max_rooms", 0) > 0) md << " (--max-rooms " << ds["max_rooms"].get<int>() << ")";
  md << "; skipped " << str(ds, "skipped_too_many_objects") << " with more than "
     << str(ds, "max_objects") << " objects and " << str(ds, "skipped_empty")
     << " without objects.\n\n";
  if (r.contains("command") && !r["command"].get<std::string>().empty()) {
    md << "Command: `" << r["command"].get<std::string>() << "`\n\n";
  }
  const bool inception = pr.value("features_are_inception", false);
  if (!pr["fid_skipped"].is_null()) {
    md << "> **FID/KID not computed.** " << pr["fid_skipped"].get<std::string>() << "\n\n";
  } else if (!inception) {
    md << "> **FID/KID below use a custom feature network, NOT Inception-v3**: they do not compare "
          "with published "
          "FID/KID values.\n\n";
  }
  bool cas_scratch = false;
  for (const auto& s : sys) {
    if (s["cas"].is_object() && !s["cas"].value("pretrained", false)) cas_scratch = true;
  }
  if (cas_scratch) {
    md << "> **CAS classifier trained from scratch** (no ImageNet AlexNet weights given with "
          "--alexnet): the "
          "numbers do not compare with the paper's.\n\n";
  }

  for (const auto& s : sys) {
    if (s["cas"].is_object() && s["cas"].value("last_epoch_loss", 0.0) > 0.65) {
      md << "> **The CAS classifier of " << s["name"].get<std::string>()
         << " barely trained** (last-epoch train "
            "BCE "
         << fmt(s["cas"]["last_epoch_loss"].get<double>(), 3) << ", ln 2 = 0.693 after "
         << s["cas"].value("steps_per_repeat", 0)
         << " steps): its CAS near 50% says little; use more rooms, "
            "--cas-epochs or a smaller --cas-batch.\n\n";
    }
  }
  // CAS sanity check (cas.h): ground truth vs the same rooms with shuffled positions.
  const Json cas_sanity = r.value("cas_sanity", Json(nullptr));
  if (cas_sanity.is_object()) {
    const std::string acc = fmt(100.0 * cas_sanity["mean"].get<double>(), 1);
    const std::string thr = fmt(100.0 * cas_sanity.value("threshold", 0.75), 0);
    const std::string bce = fmt(cas_sanity.value("last_epoch_loss", 0.0), 3);
    if (cas_sanity.value("passed", false)) {
      md << "> CAS sanity check passed: the classifier tells ground truth from the same rooms with "
            "shuffled object "
            "positions with "
         << acc << "% accuracy (>= " << thr << "%; last-epoch train BCE " << bce
         << "), so it can see misplaced furniture.\n\n";
    } else {
      md << "> **CAS is not meaningful here**: the classifier tells ground truth from the same "
            "rooms with shuffled "
            "object positions with only "
         << acc << "% accuracy (< " << thr << "%; last-epoch train BCE " << bce
         << ", ln 2 = 0.693 is chance). A CAS near 50% below says nothing about the layouts; use "
            "--cas-preset cpu, "
            "more rooms or more epochs.\n\n";
    }
  }
  md << "## Results\n\n| metric | ground truth |";
  for (const auto& s : sys) md << " " << s["name"].get<std::string>() << " |";
  md << "\n|---|---|";
  for (size_t i = 0; i < sys.size(); ++i) md << "---|";
  md << "\n";
  auto row = [&](const std::string& name, const std::string& gt_cell, auto cell) {
    md << "| " << name << " | " << gt_cell << " |";
    for (const auto& s : sys) md << " " << cell(s) << " |";
    md << "\n";
  };
  const std::string feat = inception || pr["features"].is_null() ? "" : " (not Inception)";
  row("KL divergence x1e3 (lower is better)", "0",
      [](const Json& s) { return num(s, "kl_x1e3", 2); });
  if (gt.contains("kl_x1e3_sampling_floor") && gt["kl_x1e3_sampling_floor"].is_object()) {
    row("KL x1e3 of real rooms of the other splits, as many as generated (the sampling floor: "
        "a lower KL cannot be told from noise here)",
        ms(gt["kl_x1e3_sampling_floor"], 2), [](const Json&) { return std::string("-"); });
  }
  row("FID" + feat + " (mean ± std)", "-", [](const Json& s) { return ms(s["fid"], 2); });
  row("KID x1e3" + feat + " (mean ± std)", "-", [](const Json& s) { return ms(s["kid_x1e3"], 2); });
  row("CAS % (50 is ideal)", "-", [](const Json& s) {
    const std::string c = ms(s["cas"], 1, 100.0);
    return s["cas"].is_object() && s["cas"].value("meaningful", Json(nullptr)) == Json(false)
               ? c + " (not meaningful)"
               : c;
  });
  row(std::string("CAS classifier: last-epoch train BCE (ln 2 = 0.693: learned nothing") +
          (cas_sanity.is_object() ? "; ground-truth column: the sanity check's)" : ")"),
      num(cas_sanity, "last_epoch_loss", 3),
      [](const Json& s) { return num(s["cas"], "last_epoch_loss", 3); });
  if (cas_sanity.is_object()) {
    row("CAS sanity: accuracy % on ground truth vs shuffled positions (>= " +
            fmt(100.0 * cas_sanity.value("threshold", 0.75), 0) + " for CAS to mean anything)",
        ms(cas_sanity, 1, 100.0), [](const Json&) { return std::string("-"); });
  }
  const Json& gp = gt["physical"];
  row("rooms with a collision", rate(gp, "collision_scene_rate"),
      [](const Json& s) { return rate(s["physical"], "collision_scene_rate"); });
  row("floor objects in a collision", rate(gp, "collision_object_rate"),
      [](const Json& s) { return rate(s["physical"], "collision_object_rate"); });
  row("rooms with an object out of bounds", rate(gp, "outside_scene_rate"),
      [](const Json& s) { return rate(s["physical"], "outside_scene_rate"); });
  row("objects out of bounds", rate(gp, "outside_object_rate"),
      [](const Json& s) { return rate(s["physical"], "outside_object_rate"); });
  row("wall objects with their back to the nearest wall", rate(gp, "orientation_rate"),
      [](const Json& s) { return rate(s["physical"], "orientation_rate"); });
  row("... facing, or with the back within 0.15 m of a wall (the yaw right; the rest of these in "
      "a corner, a side nearer)",
      rate(gp, "back_at_wall_rate"),
      [](const Json& s) { return rate(s["physical"], "back_at_wall_rate"); });
  row("floor objects but chairs and armchairs turned 0.5-10 degrees off the walls' directions "
      "(askew)",
      rate(gp, "tilted_rate"), [](const Json& s) { return rate(s["physical"], "tilted_rate"); });
  row("rule score (mean)", num(gt["rules"], "mean_score", 3),
      [](const Json& s) { return num(s["rules"], "mean_score", 3); });
  row("rooms passing every rule", rate(gt["rules"], "pass_rate"),
      [](const Json& s) { return rate(s["rules"], "pass_rate"); });
  row("test NLL per token (teacher forced)", "-",
      [](const Json& s) { return num(s["nll"], "per_token", 4); });
  for (const char* g : {"class", "translation", "size", "angle"}) {
    row(std::string("... ") + g + " tokens", "-", [g](const Json& s) {
      return s["nll"].contains("by_attribute") ? num(s["nll"]["by_attribute"], g, 4)
                                               : std::string("-");
    });
  }
  auto behaviour = [](const Json& s, const char* key, const char* sub) -> std::string {
    if (!s["nll"].is_object() || !s["nll"].contains("behaviour")) return "-";
    const Json& b = s["nll"]["behaviour"];
    return sub ? num(b[key], sub, 3) : num(b, key, 3);
  };
  row("copy test (C shows the layout): class copied", "-",
      [&](const Json& s) { return behaviour(s, "copy", "class"); });
  row("copy test: position x / yaw within 3 bins", "-", [&](const Json& s) {
    return behaviour(s, "copy", "tx") + " / " + behaviour(s, "copy", "yaw");
  });
  row("yaw dependence on position (total variation, 0 = none)", "-",
      [&](const Json& s) { return behaviour(s, "yaw_dependence_tv", nullptr); });
  row("position dependence on the floor plan (total variation, 0 = none)", "-",
      [&](const Json& s) { return behaviour(s, "floor_dependence_tv", nullptr); });
  // A behaviour block with rooms in it, or nullptr ("-").
  auto rooms_block = [](const Json& s, const char* key) -> const Json* {
    if (!s["nll"].is_object() || !s["nll"].contains("behaviour") ||
        !s["nll"]["behaviour"].contains(key) ||
        s["nll"]["behaviour"][key]["rooms"].get<int64_t>() == 0)
      return nullptr;
    return &s["nll"]["behaviour"][key];
  };
  row("fixed key piece (bed / sofa / table at its true pose): rooms where a drawn object lands "
      "on it / on its mirror image",
      "0.0% / -", [&](const Json& s) {
        const Json* k = rooms_block(s, "key_piece");
        return k ? rate(*k, "overlapped") + " / " + rate(*k, "mirror_overlapped")
                 : std::string("-");
      });
  row("collision flagging: rooms where the smallest floor object is less likely on the largest "
      "than at its free mirror spot / mean log-likelihood gap, mirror minus on it (nats)",
      "100% / > 0", [&](const Json& s) {
        const Json* k = rooms_block(s, "collision_flagging");
        return k ? rate(*k, "less_likely_on_it") + " / " + num(*k, "mean_gap_nats", 2)
                 : std::string("-");
      });
  for (const char* rel : {"chair_at_table", "nightstand_near_bed", "sofa_faces_tv"}) {
    row(std::string("relation placement, ") + rel +
            ": the object taken out and drawn again, class given, the rest fixed: rooms where "
            "it meets the relation / overlaps an object",
        "100% / 0.0%", [&](const Json& s) {
          if (!s["nll"].is_object() || !s["nll"].contains("behaviour") ||
              !s["nll"]["behaviour"].contains("relation_placement"))
            return std::string("-");
          const Json& rp = s["nll"]["behaviour"]["relation_placement"];
          if (!rp.contains(rel) || rp[rel]["rooms"].get<int64_t>() == 0) return std::string("-");
          return rate(rp[rel], "met") + " / " + rate(rp[rel], "colliding") + " (" +
                 std::to_string(rp[rel]["rooms"].get<int64_t>()) + " rooms)";
        });
  }
  row("synthesis ms / layout, batched", "-",
      [](const Json& s) { return num(s["time"], "batched_ms_per_layout", 1); });
  row("synthesis ms / layout, batch 1", "-",
      [](const Json& s) { return num(s["time"], "batch1_ms_per_layout", 1); });
  row("parameters (M)", "-", [](const Json& s) { return num(s, "parameters", 2, 1e-6); });
  row("objects", str(gt, "objects"), [](const Json& s) { return str(s, "objects"); });
  row("guard: objects resampled / left out / kept implausible", "-", [](const Json& s) {
    const Json& g = s.contains("guard") ? s["guard"] : Json();
    if (!g.is_object() || g.value("max_retries", 0) == 0) return std::string("-");
    return str(g, "resampled") + " / " + str(g, "dropped") + " / " + str(g, "unresolved");
  });
  row("guard: objects resampled by the test they failed first (collision / floor / orientation / "
      "height / relation)",
      "-", [](const Json& s) {
        const Json& g = s.contains("guard") ? s["guard"] : Json();
        if (!g.is_object() || g.value("max_retries", 0) == 0 || !g.contains("resampled_by_test"))
          return std::string("-");
        const Json& b = g["resampled_by_test"];
        return str(b, "collision") + " / " + str(b, "floor") + " / " + str(b, "orientation") +
               " / " + str(b, "height") + " / " + str(b, "relation");
      });
  row("guard: rooms drawn again (several key pieces)", "-", [](const Json& s) {
    const Json& g = s.contains("guard") ? s["guard"] : Json();
    if (!g.is_object() || g.value("max_retries", 0) == 0 || !g.contains("redrawn"))
      return std::string("-");
    return str(g, "redrawn");
  });
  row("guard: objects whose class was drawn again (after half the retries)", "-",
      [](const Json& s) {
        const Json& g = s.contains("guard") ? s["guard"] : Json();
        if (!g.is_object() || g.value("max_retries", 0) == 0 || !g.contains("classes_redrawn"))
          return std::string("-");
        std::vector<std::pair<int64_t, std::string>> by;  // the five classes given up most
        const Json by_label = g.value("classes_redrawn_by_label", Json::object());
        for (const auto& [label, n] : by_label.items()) by.emplace_back(-n.get<int64_t>(), label);
        std::sort(by.begin(), by.end());
        std::string top;
        for (size_t i = 0; i < by.size() && i < 5; ++i)
          top += (i > 0 ? ", " : "") + by[i].second + " " + std::to_string(-by[i].first);
        return str(g, "classes_redrawn") + (top.empty() ? "" : " (" + top + ")");
      });
  row("guard: yaw draws turned onto the walls' directions (SamplingConfig::snap_yaw_deg)", "-",
      [](const Json& s) {
        const Json& g = s.contains("guard") ? s["guard"] : Json();
        if (!g.is_object() || g.value("max_retries", 0) == 0 || !g.contains("snapped"))
          return std::string("-");
        return str(g, "snapped") + " (within " + num(g, "snap_yaw_deg", 1) + " degrees)";
      });
  row("guard: chair-at-table test (SamplingConfig::guard_chairs)", "-", [](const Json& s) {
    const Json& g = s.contains("guard") ? s["guard"] : Json();
    if (!g.is_object() || g.value("max_retries", 0) == 0 || !g.contains("chairs"))
      return std::string("-");
    if (!g.value("chairs", false)) return std::string("off");
    return "on (" + std::to_string(g.value("tables_added", int64_t{0})) +
           " tables drawn for chair sets that had none)";
  });
  md << "\n";

  md << "Plots: `class_histograms.png` (class frequencies), `renders_grid.png` (ground truth and "
        "generated rooms "
        "for the same floor plans), `attribute_histograms.png` (positions, sizes, yaw, objects per "
        "room).\n\n";
  md << "![class histograms](class_histograms.png)\n\n![renders](renders_grid.png)\n\n"
        "![attributes](attribute_histograms.png)\n\n";

  md << "## Protocol\n\n";
  md << "- Generation: " << str(pr, "generation") << ".\n";
  md << "- Renders: " << str(pr, "renders") << ".\n";
  md << "- KL: " << str(pr, "kl") << ".\n";
  md << "- Features: "
     << (pr["features"].is_null() ? std::string("none (FID/KID skipped)") : str(pr, "features"))
     << ".\n";
  md << "- FID: " << str(pr, "fid") << ".\n";
  md << "- KID: " << str(pr, "kid") << ".\n";
  if (pr["cas"].is_object()) {
    const Json& c = pr["cas"];
    md << "- CAS: " << str(c, "description") << ". Used: " << c["epochs"] << " epochs, "
       << c["repeats"] << " repeats, batch " << c["batch_size"] << ", Adam lr " << c["lr"]
       << ", input " << c["image_size"] << "x" << c["image_size"] << ", net " << str(c, "net")
       << ", " << (c.value("augment", false) ? "flip/rotation augmentation" : "no augmentation")
       << ", " << (c.value("pretrained", false) ? "ImageNet weights" : "trained from scratch")
       << " (ATISS: AlexNet, 10 epochs, 10 repeats, batch 256, lr 1e-4, 256x256, no augmentation, "
          "ImageNet weights"
       << (c.value("atiss_defaults", false) ? ": all as ATISS" : "") << ").";
    for (const auto& s : sys) {
      if (s["cas"].is_object()) {
        md << " " << s["name"].get<std::string>() << ": " << s["cas"]["train_per_class"]
           << " real + " << s["cas"]["train_per_class"] << " generated to train, "
           << s["cas"]["test_per_class"] << " + " << s["cas"]["test_per_class"] << " to test, "
           << s["cas"]["steps_per_repeat"] << " optimiser steps per repeat.";
        break;
      }
    }
    if (cas_sanity.is_object()) {
      md << " Sanity check (not ATISS) before CAS: " << str(cas_sanity, "negatives") << "; "
         << cas_sanity["train_per_class"] << " + " << cas_sanity["train_per_class"] << " to train, "
         << cas_sanity["test_per_class"] << " + " << cas_sanity["test_per_class"]
         << " to test; CAS counts as "
         << "meaningful when its accuracy is >= "
         << fmt(100.0 * cas_sanity.value("threshold", 0.75), 0) << "%.";
    } else if (!c.value("sanity_check", true)) {
      md << " No sanity check (--no-cas-sanity).";
    }
    md << "\n";
  } else {
    md << "- CAS: not run (--no-cas).\n";
  }
  md << "- Physical plausibility: " << str(pr, "physical") << ".\n";
  md << "- Rules: " << str(pr, "rules") << ".\n";
  md << "- NLL: " << str(pr, "nll") << ".\n";
  md << "- Time: " << str(pr, "time") << ".\n\n";

  md << "## Rule violations (rooms breaking each rule)\n\n| rule | ground truth |";
  for (const auto& s : sys) md << " " << s["name"].get<std::string>() << " |";
  md << "\n|---|---|";
  for (size_t i = 0; i < sys.size(); ++i) md << "---|";
  md << "\n";
  std::vector<std::string> rules;
  auto collect = [&](const Json& j) {
    if (!j.contains("layouts_breaking_rule")) return;
    for (const auto& [k, v] : j["layouts_breaking_rule"].items()) {
      if (std::find(rules.begin(), rules.end(), k) == rules.end()) rules.push_back(k);
    }
  };
  collect(gt["rules"]);
  for (const auto& s : sys) collect(s["rules"]);
  std::sort(rules.begin(), rules.end());
  for (const auto& rule : rules) {
    auto cnt = [&](const Json& j) {
      const Json& b = j["layouts_breaking_rule"];
      return b.contains(rule) ? b[rule].dump() : std::string("0");
    };
    md << "| " << rule << " | " << cnt(gt["rules"]) << " |";
    for (const auto& s : sys) md << " " << cnt(s["rules"]) << " |";
    md << "\n";
  }
  md << by_class_section(gt, sys);
  md << "\n## Models\n\n";
  for (const auto& s : sys) {
    md << "- " << s["name"].get<std::string>() << ": `" << s["model"].get<std::string>()
       << "`, refresh " << s["refresh"].get<std::string>() << ", " << s["parameters"]
       << " parameters";
    if (s["train_state"].is_object() && s["train_state"].contains("step"))
      md << ", trained " << s["train_state"]["step"] << " steps";
    md << "\n";
  }
  if (r.contains("timings")) {
    const Json& t = r["timings"];
    md << "\nRun time: " << num(t, "total_seconds", 1) << " s (generation "
       << num(t, "generation_seconds", 1) << " s, renders " << num(t, "render_seconds", 1)
       << " s, features + FID/KID " << num(t, "feature_seconds", 1) << " s, CAS "
       << num(t, "cas_seconds", 1) << " s).\n";
  }
  return md.str();
}

}  // namespace cofs
