// Top-down layout renders with cairo (PNG, SVG, RGB bytes) and the class colour table.
//
// One drawing routine (draw_scene) serves every output: it works in world units (the
// cairo matrix maps the window [-side, side]^2 onto the image like the ATISS camera,
// see floor_mask.h) and sizes strokes and text in pixels scaled by size / 768, so that a
// 256 px and a 2048 px render look alike. The "fid" style is the bare evaluation render.
#include "render/render.h"

#include "render/cairo_util.h"

#include <cairo-svg.h>
#include <cairo.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <memory>
#include <numeric>
#include <stdexcept>
#include <string>

#include "core/error.h"
#include "core/file_io.h"
#include "layout/geometry.h"
#include "layout/room_type.h"

namespace cofs {

namespace {

using Rgb = std::array<uint8_t, 3>;

// Grouped by function so that a glance at a render tells beds (blues), storage
// (purples/browns), tables (ambers), sofas (greens), armchairs (teals), chairs (reds)
// and lamps (yellows) apart. docs/render.md shows the same table.
const std::vector<std::pair<std::string, Rgb>>& color_table() {
  static const std::vector<std::pair<std::string, Rgb>> table = {
      // beds
      {"double_bed", {66, 113, 196}},
      {"single_bed", {94, 153, 222}},
      {"kids_bed", {130, 190, 235}},
      // storage
      {"wardrobe", {142, 92, 168}},
      {"cabinet", {166, 124, 186}},
      {"children_cabinet", {196, 160, 214}},
      {"wine_cabinet", {128, 32, 64}},
      {"bookshelf", {120, 84, 60}},
      {"shelf", {160, 120, 92}},
      {"tv_stand", {90, 90, 100}},
      {"nightstand", {222, 137, 72}},
      // tables
      {"table", {196, 156, 96}},
      {"desk", {176, 136, 56}},
      {"dressing_table", {230, 150, 170}},
      {"coffee_table", {214, 178, 120}},
      {"dining_table", {186, 110, 60}},
      {"console_table", {150, 130, 80}},
      {"corner_side_table", {200, 190, 110}},
      {"round_end_table", {226, 200, 140}},
      // sofas
      {"sofa", {72, 160, 110}},
      {"multi_seat_sofa", {52, 140, 90}},
      {"loveseat_sofa", {104, 186, 132}},
      {"l_shaped_sofa", {34, 110, 74}},
      {"chaise_longue_sofa", {140, 200, 150}},
      {"lazy_sofa", {170, 214, 120}},
      // armchairs
      {"armchair", {40, 160, 160}},
      {"lounge_chair", {80, 190, 190}},
      // chairs and stools
      {"chair", {214, 96, 77}},
      {"dining_chair", {232, 120, 90}},
      {"chinese_chair", {178, 64, 52}},
      {"dressing_chair", {240, 170, 190}},
      {"stool", {244, 190, 120}},
      // lamps
      {"ceiling_lamp", {250, 214, 60}},
      {"pendant_lamp", {255, 184, 28}},
  };
  return table;
}

// Colours of the people's render (docs/render.md).
constexpr Rgb kBackground = {247, 247, 245};
constexpr Rgb kFloor = {234, 227, 214};
constexpr Rgb kGrid = {219, 211, 195};
constexpr Rgb kWall = {74, 74, 74};
constexpr Rgb kText = {34, 34, 34};

struct Rgbd {
  double r, g, b;
};
// c / 255 reaches cairo's 8-bit surfaces unchanged.
Rgbd to_d(Rgb c) {
  return {c[0] / 255.0, c[1] / 255.0, c[2] / 255.0};
}
Rgbd shade(Rgbd c, double f) {
  return {c.r * f, c.g * f, c.b * f};
}
void set_rgb(cairo_t* cr, Rgbd c, double a = 1.0) {
  cairo_set_source_rgba(cr, c.r, c.g, c.b, a);
}
void set_rgb(cairo_t* cr, Rgb c) {
  set_rgb(cr, to_d(c));
}

struct Frame {
  int size = 0;                                                // the square scene part, pixels
  int legend_width = 0;                                        // extra pixels on the right
  double side = 0.0;                                           // half window, metres
  double mpp = 0.0;                                            // metres per pixel
  double k = 1.0;                                              // stroke/text scale: size / 768
  double px(double pixels) const { return pixels * k * mpp; }  // scaled pixels -> metres
};

double resolve_side(const Layout& layout, const RenderOptions& opts) {
  if (opts.room_side != 0.0f) {
    if (!(opts.room_side > 0.0f) || !std::isfinite(opts.room_side) || opts.room_side > 1000.0f) {
      throw InputError("render: room_side must be in (0, 1000] metres, got " +
                       std::to_string(opts.room_side));
    }
    return opts.room_side;
  }
  try {
    return room_type(layout.room_type).room_side;
  } catch (const InputError& e) {
    throw InputError(std::string("render: cannot pick the window (pass a room side): ") + e.what());
  }
}

void footprint_path(cairo_t* cr, const Footprint& f) {
  cairo_move_to(cr, f[0].x, f[0].z);
  for (size_t i = 1; i < 4; ++i) cairo_line_to(cr, f[i].x, f[i].z);
  cairo_close_path(cr);
}

struct Rect {
  double x0, y0, x1, y1;
  bool overlaps(const Rect& o) const { return x0 < o.x1 && o.x0 < x1 && y0 < o.y1 && o.y0 < y1; }
};

// A label: text centred at device point (x, y), turned by `angle` (radians).
struct Label {
  std::string text;
  double x = 0, y = 0, angle = 0, font_px = 0;
  Rect box{};  // device-space bounds, halo included
};

// Sizes a label (shrinking the font down to 75% to fit `max_width_px`) and computes
// its device-space bounds.
Label measure_label(cairo_t* cr, const std::string& text, double x, double y, double angle,
                    double font_px, double max_width_px) {
  cairo_save(cr);
  cairo_identity_matrix(cr);
  cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, font_px);
  cairo_text_extents_t te;
  cairo_text_extents(cr, text.c_str(), &te);
  if (max_width_px > 0 && te.x_advance > max_width_px) {
    font_px *= std::max(0.75, max_width_px / te.x_advance);
    cairo_set_font_size(cr, font_px);
    cairo_text_extents(cr, text.c_str(), &te);
  }
  cairo_restore(cr);
  const double pad = std::max(2.0, font_px * 0.2);
  const double w = te.width + 2 * pad, h = te.height + 2 * pad;
  const double c = std::abs(std::cos(angle)), s = std::abs(std::sin(angle));
  const double hx = (c * w + s * h) / 2, hy = (s * w + c * h) / 2;
  return {text, x, y, angle, font_px, {x - hx, y - hy, x + hx, y + hy}};
}

// Draws a label with a light halo for legibility.
void draw_label(cairo_t* cr, const Label& l) {
  cairo_save(cr);
  cairo_identity_matrix(cr);
  cairo_translate(cr, l.x, l.y);
  cairo_rotate(cr, l.angle);
  cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, l.font_px);
  cairo_text_extents_t te;
  cairo_text_extents(cr, l.text.c_str(), &te);
  cairo_move_to(cr, -te.x_bearing - te.width / 2.0, -te.y_bearing - te.height / 2.0);
  cairo_text_path(cr, l.text.c_str());
  cairo_set_source_rgba(cr, 1, 1, 1, 0.85);
  cairo_set_line_width(cr, std::max(2.0, l.font_px * 0.28));
  cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
  cairo_stroke_preserve(cr);
  set_rgb(cr, kText);
  cairo_fill(cr);
  cairo_restore(cr);
}

// The label of an object: along the long side of its footprint when it is clearly
// elongated (reading left to right, or bottom to top), horizontal otherwise.
Label object_label(cairo_t* cr, const Object& o, const Frame& fr) {
  double x = o.position.x, y = o.position.z;
  cairo_user_to_device(cr, &x, &y);
  const double font = std::max(8.0, 12.0 * fr.k);
  const double hx = o.half_size.x, hz = o.half_size.z;
  const double long_px = 2.0 * std::max(hx, hz) / fr.mpp,
               short_px = 2.0 * std::min(hx, hz) / fr.mpp;
  double angle = 0.0, width = long_px;
  if (!is_ceiling_object(o.label) && std::max(hx, hz) > 1.3 * std::min(hx, hz)) {
    const Vec2 axis = hx >= hz ? rotate_yaw({1.0, 0.0}, o.yaw) : rotate_yaw({0.0, 1.0}, o.yaw);
    angle = std::atan2(axis.z, axis.x);  // the device frame has the same orientation
    while (angle > M_PI / 2 + 1e-6) angle -= M_PI;
    while (angle <= -M_PI / 2 + 1e-6) angle += M_PI;
    if (std::abs(std::abs(angle) - M_PI / 2) < 0.05) angle = -M_PI / 2;
    // Horizontal text in a near-horizontal box reads better than a slight tilt.
    if (std::abs(angle) < 0.05) angle = 0.0;
  } else {
    width = std::max(short_px, long_px);
  }
  return measure_label(cr, o.label, x, y, angle, font, 0.92 * std::max(width, 30.0 * fr.k));
}

// Object indices with floor objects before ceiling objects, each group stably sorted by
// `before` (a strict weak order on objects).
template <typename Before>
std::vector<size_t> floor_then_ceiling(const Layout& layout, Before before) {
  std::vector<size_t> order(layout.objects.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    const Object& oa = layout.objects[a];
    const Object& ob = layout.objects[b];
    const bool ca = is_ceiling_object(oa.label), cb = is_ceiling_object(ob.label);
    if (ca != cb) return cb;  // ceiling objects last
    return before(oa, ob);
  });
  return order;
}

// Labels of all objects, larger footprints first (ceiling objects after floor ones); a
// label that would overlap one already placed is left out (the legend names it).
void draw_labels(cairo_t* cr, const Layout& layout, const Frame& fr) {
  const std::vector<size_t> order = floor_then_ceiling(
      layout,
      [](const Object& a, const Object& b) { return footprint_area(a) > footprint_area(b); });
  std::vector<Rect> placed;
  for (size_t i : order) {
    const Label l = object_label(cr, layout.objects[i], fr);
    if (std::any_of(placed.begin(), placed.end(), [&](const Rect& r) { return r.overlaps(l.box); }))
      continue;
    placed.push_back(l.box);
    draw_label(cr, l);
  }
}

std::vector<size_t> draw_order(const Layout& layout) {
  return floor_then_ceiling(layout, [](const Object& a, const Object& b) {
    return a.position.y + a.half_size.y < b.position.y + b.half_size.y;  // lowest top first
  });
}

void draw_box(cairo_t* cr, const Object& o, const Frame& fr, bool fid, bool marks) {
  const Footprint f = footprint(o);
  const Rgbd c = to_d(class_color(o.label));
  if (fid) {
    footprint_path(cr, f);
    set_rgb(cr, c);
    cairo_fill(cr);
    return;
  }
  // Soft shadow, offset down-right in the image.
  cairo_save(cr);
  cairo_translate(cr, fr.px(1.5), fr.px(2.0));
  footprint_path(cr, f);
  cairo_set_source_rgba(cr, 0, 0, 0, 0.16);
  cairo_fill(cr);
  cairo_restore(cr);

  footprint_path(cr, f);
  set_rgb(cr, c);
  cairo_fill_preserve(cr);
  set_rgb(cr, shade(c, 0.6));
  cairo_set_line_width(cr, fr.px(1.5));
  cairo_set_line_join(cr, CAIRO_LINE_JOIN_MITER);
  cairo_stroke(cr);
  if (!marks) return;

  // Front mark: the front edge (local +z: corners 2 and 3 of the footprint) drawn bold,
  // and a small triangle behind it pointing along front_direction.
  const Rgbd dark = shade(c, 0.42);
  const Vec2 d = front_direction(o.yaw);
  const Vec2 a = f[2], b = f[3];
  const double inset = fr.px(1.6);
  cairo_move_to(cr, a.x - d.x * inset, a.z - d.z * inset);
  cairo_line_to(cr, b.x - d.x * inset, b.z - d.z * inset);
  set_rgb(cr, dark);
  cairo_set_line_width(cr, fr.px(3.2));
  cairo_set_line_cap(cr, CAIRO_LINE_CAP_BUTT);
  cairo_stroke(cr);
  const double depth = 2.0 * o.half_size.z, width = 2.0 * o.half_size.x;
  const double h = std::clamp(0.22 * depth, fr.px(5.0), std::min(0.18, 0.45 * depth));
  const double w = std::min(0.75 * h, 0.35 * width);
  if (h <= 0.0 || w <= 0.0) return;
  const Vec2 m = {(a.x + b.x) / 2.0, (a.z + b.z) / 2.0};
  const Vec2 e = {b.x - a.x, b.z - a.z};
  const double el = std::hypot(e.x, e.z);
  if (el <= 0.0) return;
  const Vec2 u = {e.x / el, e.z / el};
  const double gap = fr.px(4.0);
  const Vec2 apex = {m.x - d.x * gap, m.z - d.z * gap};
  const Vec2 base = {m.x - d.x * (gap + h), m.z - d.z * (gap + h)};
  cairo_move_to(cr, apex.x, apex.z);
  cairo_line_to(cr, base.x + u.x * w, base.z + u.z * w);
  cairo_line_to(cr, base.x - u.x * w, base.z - u.z * w);
  cairo_close_path(cr);
  set_rgb(cr, dark, 0.85);
  cairo_fill(cr);
}

void draw_ceiling_object(cairo_t* cr, const Object& o, const Frame& fr, bool fid) {
  const Rgbd c = to_d(class_color(o.label));
  const double r = std::max(o.half_size.x, o.half_size.z);
  cairo_new_sub_path(cr);
  cairo_arc(cr, o.position.x, o.position.z, r, 0.0, 2.0 * M_PI);
  set_rgb(cr, c, fid ? 0.5 : 0.3);
  if (fid) {
    cairo_fill(cr);
    return;
  }
  cairo_fill_preserve(cr);
  const double dash[2] = {fr.px(6.0), fr.px(4.0)};
  cairo_set_dash(cr, dash, 2, 0.0);
  cairo_set_line_width(cr, fr.px(2.0));
  set_rgb(cr, shade(c, 0.7));
  cairo_stroke(cr);
  cairo_set_dash(cr, nullptr, 0, 0.0);
  // A small cross at the centre: the hanging point.
  const double s = std::min(r * 0.35, fr.px(7.0));
  cairo_move_to(cr, o.position.x - s, o.position.z);
  cairo_line_to(cr, o.position.x + s, o.position.z);
  cairo_move_to(cr, o.position.x, o.position.z - s);
  cairo_line_to(cr, o.position.x, o.position.z + s);
  cairo_set_line_width(cr, fr.px(1.5));
  set_rgb(cr, shade(c, 0.55));
  cairo_stroke(cr);
}

void draw_grid(cairo_t* cr, const FloorPlan& floor, const Frame& fr) {
  cairo_save(cr);
  cairo_floor_path(cr, floor);
  cairo_set_fill_rule(cr, CAIRO_FILL_RULE_EVEN_ODD);
  cairo_clip(cr);
  const double step = fr.side > 4.0 ? 1.0 : 0.5;
  const int n = static_cast<int>(std::ceil(fr.side / step));
  for (int i = -n; i <= n; ++i) {
    const double v = i * step;
    cairo_move_to(cr, v, -fr.side);
    cairo_line_to(cr, v, fr.side);
    cairo_move_to(cr, -fr.side, v);
    cairo_line_to(cr, fr.side, v);
  }
  set_rgb(cr, kGrid);
  cairo_set_line_width(cr, fr.px(1.0));
  cairo_stroke(cr);
  cairo_restore(cr);
}

// A 1 m scale bar in the bottom-left corner (device coordinates).
void draw_scale_bar(cairo_t* cr, const Frame& fr) {
  cairo_save(cr);
  cairo_identity_matrix(cr);
  const double len = 1.0 / fr.mpp;  // pixels per metre
  const double x0 = 14.0 * fr.k, y0 = fr.size - 14.0 * fr.k, tick = 5.0 * fr.k;
  cairo_move_to(cr, x0, y0 - tick);
  cairo_line_to(cr, x0, y0);
  cairo_line_to(cr, x0 + len, y0);
  cairo_line_to(cr, x0 + len, y0 - tick);
  set_rgb(cr, kWall);
  cairo_set_line_width(cr, std::max(1.0, 2.0 * fr.k));
  cairo_stroke(cr);
  cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, std::max(8.0, 12.0 * fr.k));
  cairo_text_extents_t te;
  cairo_text_extents(cr, "1 m", &te);
  cairo_move_to(cr, x0 + len / 2.0 - te.width / 2.0 - te.x_bearing, y0 - tick - 3.0 * fr.k);
  set_rgb(cr, kText);
  cairo_show_text(cr, "1 m");
  cairo_restore(cr);
}

struct LegendEntry {
  std::string label;
  int count = 0;
};

std::vector<LegendEntry> legend_entries(const Layout& layout) {
  std::map<std::string, int> counts;
  for (const auto& o : layout.objects) ++counts[o.label];
  std::vector<LegendEntry> out;
  for (const auto& [label, n] : counts) out.push_back({label, n});
  return out;
}

double legend_font_px(const Frame& fr, size_t n_entries) {
  double fs = std::max(9.0, 14.0 * fr.k);
  const double avail = fr.size - 4.5 * fs;  // below the title and scene id
  if (n_entries > 0) fs = std::min(fs, avail / (1.7 * static_cast<double>(n_entries)));
  return std::max(5.0, fs);
}

std::string legend_text(const LegendEntry& e) {
  return e.count > 1 ? e.label + "  \xC3\x97" + std::to_string(e.count) : e.label;  // "×n"
}

int legend_width(const Layout& layout, const Frame& fr) {
  const auto entries = legend_entries(layout);
  const double fs = legend_font_px(fr, entries.size());
  const CairoSurface s = make_image_surface(CAIRO_FORMAT_A8, 1, 1, "render: legend");
  const CairoContext ctx = make_context(s.get(), "render: legend");
  cairo_t* cr = ctx.get();
  cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, fs);
  double w = 0.0;
  for (const auto& e : entries) {
    cairo_text_extents_t te;
    cairo_text_extents(cr, legend_text(e).c_str(), &te);
    w = std::max(w, te.x_advance);
  }
  cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_BOLD);
  cairo_set_font_size(cr, fs * 1.1);
  cairo_text_extents_t te;
  const std::string title = layout.room_type.empty() ? "layout" : layout.room_type;
  cairo_text_extents(cr, title.c_str(), &te);
  w = std::max(w, te.x_advance - 1.6 * fs);
  cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, fs * 0.8);
  cairo_text_extents(cr, layout.scene_id.c_str(), &te);
  w = std::max(w, te.x_advance - 1.6 * fs);
  return static_cast<int>(std::ceil(w + 4.2 * fs));
}

void draw_legend(cairo_t* cr, const Layout& layout, const Frame& fr) {
  const auto entries = legend_entries(layout);
  const double fs = legend_font_px(fr, entries.size());
  cairo_save(cr);
  cairo_identity_matrix(cr);
  const double x0 = fr.size;
  cairo_rectangle(cr, x0, 0, fr.legend_width, fr.size);
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_fill(cr);
  cairo_move_to(cr, x0 + 0.5, 0);
  cairo_line_to(cr, x0 + 0.5, fr.size);
  cairo_set_source_rgb(cr, 0.85, 0.85, 0.85);
  cairo_set_line_width(cr, 1.0);
  cairo_stroke(cr);

  const double pad = 1.0 * fs;
  double y = pad + fs;
  cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_BOLD);
  cairo_set_font_size(cr, fs * 1.1);
  set_rgb(cr, kText);
  cairo_move_to(cr, x0 + pad, y);
  cairo_show_text(cr,
                  (layout.room_type.empty() ? std::string("layout") : layout.room_type).c_str());
  cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  if (!layout.scene_id.empty()) {
    y += 1.3 * fs;
    cairo_set_font_size(cr, fs * 0.8);
    cairo_set_source_rgb(cr, 0.45, 0.45, 0.45);
    cairo_move_to(cr, x0 + pad, y);
    cairo_show_text(cr, layout.scene_id.c_str());
  }
  y += 0.9 * fs;
  cairo_set_font_size(cr, fs);
  for (const auto& e : entries) {
    y += 1.7 * fs;
    const Rgbd c = to_d(class_color(e.label));
    const double sw = 1.1 * fs;
    const double sx = x0 + pad, sy = y - 0.9 * fs;
    if (is_ceiling_object(e.label)) {
      cairo_new_sub_path(cr);
      cairo_arc(cr, sx + sw / 2, sy + sw / 2, sw / 2, 0, 2 * M_PI);
      set_rgb(cr, c, 0.45);
      cairo_fill_preserve(cr);
    } else {
      cairo_rectangle(cr, sx, sy, sw, sw);
      set_rgb(cr, c);
      cairo_fill_preserve(cr);
    }
    set_rgb(cr, shade(c, 0.6));
    cairo_set_line_width(cr, 1.0);
    cairo_stroke(cr);
    set_rgb(cr, kText);
    cairo_move_to(cr, sx + sw + 0.6 * fs, y);
    cairo_show_text(cr, legend_text(e).c_str());
  }
  cairo_restore(cr);
}

// Draws the whole picture onto `cr` (device space = pixels of the output).
void draw_scene(cairo_t* cr, const Layout& layout, const RenderOptions& opts, const Frame& fr) {
  const bool fid = opts.fid_style;
  cairo_save(cr);
  // Background of the whole surface.
  if (fid) {
    cairo_set_source_rgb(cr, 0, 0, 0);
  } else {
    set_rgb(cr, kBackground);
  }
  cairo_paint(cr);

  // World frame: x right, z down, window [-side, side]^2 (the ATISS camera).
  cairo_scale(cr, fr.size / (2.0 * fr.side), fr.size / (2.0 * fr.side));
  cairo_translate(cr, fr.side, fr.side);
  cairo_rectangle(cr, -fr.side, -fr.side, 2 * fr.side, 2 * fr.side);
  cairo_clip(cr);

  // Floor.
  cairo_set_fill_rule(cr, CAIRO_FILL_RULE_EVEN_ODD);
  cairo_floor_path(cr, layout.floor);
  if (fid) {
    cairo_set_source_rgb(cr, 1, 1, 1);
    cairo_fill(cr);
  } else {
    set_rgb(cr, kFloor);
    cairo_fill(cr);
    draw_grid(cr, layout.floor, fr);
  }
  cairo_set_fill_rule(cr, CAIRO_FILL_RULE_WINDING);

  const std::vector<size_t> order = draw_order(layout);
  for (size_t i : order) {
    const Object& o = layout.objects[i];
    if (is_ceiling_object(o.label)) continue;
    draw_box(cr, o, fr, fid, opts.front_marks);
  }
  if (!fid) {
    // Walls over the furniture edges that touch them.
    cairo_floor_path(cr, layout.floor);
    set_rgb(cr, kWall);
    cairo_set_line_width(cr, fr.px(3.5));
    cairo_set_line_join(cr, CAIRO_LINE_JOIN_MITER);
    cairo_stroke(cr);
  }
  for (size_t i : order) {
    const Object& o = layout.objects[i];
    if (is_ceiling_object(o.label)) draw_ceiling_object(cr, o, fr, fid);
  }

  if (!fid && opts.labels) {
    draw_labels(cr, layout, fr);
  }
  cairo_restore(cr);  // back to device space, no clip
  if (!fid) draw_scale_bar(cr, fr);
  if (!fid && opts.legend) draw_legend(cr, layout, fr);
}

Frame make_frame(const Layout& layout, const RenderOptions& opts) {
  validate_layout(layout);
  if (opts.size < kMinRenderSize || opts.size > kMaxRenderSize) {
    throw InputError("render: size must be in [16, 8192] pixels, got " + std::to_string(opts.size));
  }
  Frame fr;
  fr.size = opts.size;
  fr.side = resolve_side(layout, opts);
  fr.mpp = 2.0 * fr.side / fr.size;
  fr.k = fr.size / 768.0;
  fr.legend_width = (opts.legend && !opts.fid_style) ? legend_width(layout, fr) : 0;
  return fr;
}

}  // namespace

const std::vector<std::pair<std::string, std::array<uint8_t, 3>>>& class_color_table() {
  return color_table();
}

std::array<uint8_t, 3> class_color(const std::string& label) {
  for (const auto& [name, c] : color_table()) {
    if (name == label) return c;
  }
  return kUnknownClassColor;
}

RenderOptions fid_render_options() {
  RenderOptions o;
  o.size = 256;
  o.fid_style = true;
  o.front_marks = false;
  o.labels = false;
  o.legend = false;
  return o;
}

void check_render_size(int size, const std::string& option) {
  if (size < kMinRenderSize || size > kMaxRenderSize) {
    throw InputError(option + " must be in [" + std::to_string(kMinRenderSize) + ", " +
                     std::to_string(kMaxRenderSize) + "], got " + std::to_string(size));
  }
}

Image render_image(const Layout& layout, const RenderOptions& opts) {
  const Frame fr = make_frame(layout, opts);
  const int width = fr.size + fr.legend_width, height = fr.size;
  const CairoSurface surf = make_image_surface(CAIRO_FORMAT_ARGB32, width, height, "render");
  {
    const CairoContext cr = make_context(surf.get(), "render");
    draw_scene(cr.get(), layout, opts, fr);
    check_cairo(cairo_status(cr.get()), "render: drawing failed");
  }
  cairo_surface_flush(surf.get());
  // CAIRO_FORMAT_ARGB32: one native-endian uint32 per pixel, 0xAARRGGBB, colours
  // premultiplied by alpha (bytes B, G, R, A on little-endian machines). Read whole
  // words so that the byte order does not matter, and undo the premultiplication.
  const unsigned char* data = cairo_image_surface_get_data(surf.get());
  const int stride = cairo_image_surface_get_stride(surf.get());
  Image img;
  img.width = width;
  img.height = height;
  img.rgb.resize(static_cast<size_t>(width) * static_cast<size_t>(height) * 3);
  for (int y = 0; y < height; ++y) {
    const unsigned char* row = data + static_cast<size_t>(y) * static_cast<size_t>(stride);
    uint8_t* out = img.rgb.data() + static_cast<size_t>(y) * static_cast<size_t>(width) * 3;
    for (int x = 0; x < width; ++x) {
      uint32_t p;
      std::memcpy(&p, row + static_cast<size_t>(x) * 4, 4);
      const uint32_t a = p >> 24;
      uint32_t r = (p >> 16) & 0xFF, g = (p >> 8) & 0xFF, b = p & 0xFF;
      if (a == 0) {
        r = g = b = 0;
      } else if (a < 255) {
        r = std::min<uint32_t>(255, (r * 255 + a / 2) / a);
        g = std::min<uint32_t>(255, (g * 255 + a / 2) / a);
        b = std::min<uint32_t>(255, (b * 255 + a / 2) / a);
      }
      out[static_cast<size_t>(x) * 3 + 0] = static_cast<uint8_t>(r);
      out[static_cast<size_t>(x) * 3 + 1] = static_cast<uint8_t>(g);
      out[static_cast<size_t>(x) * 3 + 2] = static_cast<uint8_t>(b);
    }
  }
  return img;
}

void write_png(const Image& img, const std::filesystem::path& path) {
  if (img.width <= 0 || img.height <= 0 ||
      img.rgb.size() != static_cast<size_t>(img.width) * static_cast<size_t>(img.height) * 3) {
    throw std::invalid_argument("write_png: image of " + std::to_string(img.width) + "x" +
                                std::to_string(img.height) + " with " +
                                std::to_string(img.rgb.size()) + " bytes");
  }
  // RGB24 (0x00RRGGBB words): cairo writes an 8-bit RGB PNG without alpha.
  const CairoSurface surf =
      make_image_surface(CAIRO_FORMAT_RGB24, img.width, img.height, "write_png");
  cairo_surface_flush(surf.get());
  unsigned char* data = cairo_image_surface_get_data(surf.get());
  const int stride = cairo_image_surface_get_stride(surf.get());
  for (int y = 0; y < img.height; ++y) {
    const uint8_t* in =
        img.rgb.data() + static_cast<size_t>(y) * static_cast<size_t>(img.width) * 3;
    unsigned char* row = data + static_cast<size_t>(y) * static_cast<size_t>(stride);
    for (int x = 0; x < img.width; ++x) {
      const uint32_t p = 0xFF000000u | (uint32_t{in[x * 3]} << 16) |
                         (uint32_t{in[x * 3 + 1]} << 8) | uint32_t{in[x * 3 + 2]};
      std::memcpy(row + static_cast<size_t>(x) * 4, &p, 4);
    }
  }
  cairo_surface_mark_dirty(surf.get());
  write_file_atomic(path, cairo_png_bytes(surf.get(), "render: PNG encoding failed"));
}

void render_png(const Layout& layout, const std::filesystem::path& path,
                const RenderOptions& opts) {
  write_png(render_image(layout, opts), path);
}

std::string render_svg_string(const Layout& layout, const RenderOptions& opts) {
  const Frame fr = make_frame(layout, opts);
  std::string bytes;
  {
    const CairoSurface surf =
        make_svg_surface(&bytes, fr.size + fr.legend_width, fr.size, "render");
    {
      const CairoContext cr = make_context(surf.get(), "render");
      draw_scene(cr.get(), layout, opts, fr);
      check_cairo(cairo_status(cr.get()), "render: drawing failed");
    }
    cairo_surface_finish(surf.get());
    check_cairo(cairo_surface_status(surf.get()), "render: SVG encoding failed");
  }
  return bytes;
}

void render_svg(const Layout& layout, const std::filesystem::path& path,
                const RenderOptions& opts) {
  write_file_atomic(path, render_svg_string(layout, opts));
}

}  // namespace cofs
