#include "host/render/contact_sheet.h"

#include <algorithm>
#include <cstdio>

#include "host/core/errors.h"
#include "host/render/heat_map.h"
#include "host/render/text.h"

namespace keysmith {

namespace {

constexpr int kPad = 8;
constexpr Rgba kTitleColor = {0.95f, 0.95f, 0.95f, 1.0f};
constexpr Rgba kHeaderColor = {0.88f, 0.88f, 0.88f, 1.0f};
constexpr Rgba kCaptionColor = {0.70f, 0.70f, 0.70f, 1.0f};
constexpr Rgba kPlaceholder = {0.13f, 0.135f, 0.145f, 1.0f};

}  // namespace

Image compose_sheet(const SheetLayout& layout) {
  const int columns = std::max(1, layout.columns);
  const int rows = static_cast<int>((layout.cells.size() + columns - 1) / columns);
  int cell_w = 0, cell_h = 0;
  for (const Image& cell : layout.cells)
    if (!cell.empty()) cell_w = cell.width, cell_h = cell.height;
  if (cell_w == 0) throw std::invalid_argument("compose_sheet: no cell has an image");

  const TextStyle title{18, true, kTitleColor, TextAlign::left};
  const TextStyle header{14, true, kHeaderColor, TextAlign::center};
  const TextStyle row_header{14, true, kHeaderColor, TextAlign::right};
  const TextStyle caption{12, false, kCaptionColor, TextAlign::center};
  const int title_h = layout.title.empty() ? 0 : 34;
  const int header_h = layout.column_headers.empty() ? 0 : 24;
  const int caption_h = layout.captions.empty() ? 0 : 18;
  int row_header_w = 0;
  for (const std::string& h : layout.row_headers)
    row_header_w = std::max(row_header_w, text_width(h, row_header) + 2 * kPad);

  const int grid_x = kPad + row_header_w, grid_y = kPad + title_h + header_h;
  const int pitch_x = cell_w + kPad, pitch_y = cell_h + caption_h + kPad;
  const int width = std::max(grid_x + columns * pitch_x, layout.footer.width + 2 * kPad);
  const int height = grid_y + rows * pitch_y + (layout.footer.empty() ? 0 : layout.footer.height + kPad);
  Image sheet(width, height, kSheetBackground);

  if (title_h) draw_text(sheet, kPad, kPad + 20, layout.title, title);
  for (size_t c = 0; c < layout.column_headers.size(); ++c)
    draw_text(sheet, grid_x + static_cast<int>(c) * pitch_x + cell_w / 2, grid_y - 8, layout.column_headers[c], header);
  for (size_t r = 0; r < layout.row_headers.size(); ++r)
    draw_text(sheet, grid_x - kPad, grid_y + static_cast<int>(r) * pitch_y + cell_h / 2 + 5, layout.row_headers[r],
              row_header);
  for (size_t i = 0; i < layout.cells.size(); ++i) {
    const int x = grid_x + static_cast<int>(i % columns) * pitch_x,
              y = grid_y + static_cast<int>(i / columns) * pitch_y;
    if (layout.cells[i].empty()) {
      Image placeholder(cell_w, cell_h, kPlaceholder);  // its own image: the text is clipped to the cell
      draw_text(placeholder, cell_w / 2, cell_h / 2 + 4, "not in this set", caption);
      paste(sheet, placeholder, x, y);
    } else {
      paste(sheet, layout.cells[i], x, y);
    }
    if (caption_h && i < layout.captions.size())
      draw_text(sheet, x + cell_w / 2, y + cell_h + caption_h - 5, layout.captions[i], caption);
  }
  if (!layout.footer.empty())
    paste(sheet, layout.footer, (width - layout.footer.width) / 2, height - layout.footer.height - kPad / 2);
  return sheet;
}

Image contact_sheet(const std::vector<RenderedShape>& shapes, const std::vector<View>& views, const std::string& title,
                    int columns, const Image& footer) {
  SheetLayout layout;
  layout.title = title;
  layout.footer = footer;
  if (views.size() == 1) {
    layout.columns = columns;
    for (const RenderedShape& s : shapes) {
      layout.cells.push_back(s.views.front());
      layout.captions.push_back(s.caption.empty() ? s.name : s.name + "  " + s.caption);
    }
  } else {
    layout.columns = static_cast<int>(views.size());
    for (View v : views) layout.column_headers.push_back(view_name(v));
    for (const RenderedShape& s : shapes) {
      layout.row_headers.push_back(s.caption.empty() ? s.name : s.name + "  " + s.caption);
      layout.cells.insert(layout.cells.end(), s.views.begin(), s.views.end());
    }
  }
  return compose_sheet(layout);
}

namespace {

std::string max_caption(double percent) {
  char buffer[48];
  std::snprintf(buffer, sizeof buffer, "max %.2f%%", percent);
  return buffer;
}

// Same vertices and the same neutral (to 1e-5 of its diagonal, float
// storage): a result for the reference's character. A source character's
// distance to the reference would measure identity, not the expression.
bool same_character(const BlendshapeSet& a, const BlendshapeSet& b) {
  if (a.vertex_count() != b.vertex_count()) return false;
  const double diagonal = bounding_box_diagonal(b.neutral.V);
  return (a.neutral.V - b.neutral.V).rowwise().norm().maxCoeff() <= 1e-5 * diagonal;
}

}  // namespace

Image comparison_sheet(const std::vector<SheetColumn>& columns, const ComparisonOptions& options) {
  if (columns.empty() || options.rows.empty()) throw std::invalid_argument("comparison_sheet: no columns or no rows");
  SetRenderOptions render = options.render;
  render.views.resize(1);
  const SheetColumn* reference = nullptr;
  if (options.heat_against) {
    for (const SheetColumn& c : columns)
      if (c.label == *options.heat_against) reference = &c;
    if (!reference) throw std::invalid_argument("comparison_sheet: no column '" + *options.heat_against + "'");
  }
  auto has = [](const SheetColumn& c, const std::string& name) {
    return c.set.find(name) >= 0 || name == kNeutralName;
  };
  for (const std::string& row : options.rows) {
    bool anywhere = false;
    for (const SheetColumn& c : columns) anywhere = anywhere || has(c, row);
    if (!anywhere) throw InputError(columns.front().path + ": no shape '" + row + "' in any column");
  }

  // Which columns get a heat-map column beside them, and the distances shown
  // there, so that one scale serves the whole sheet.
  std::vector<bool> heat(columns.size(), false);
  std::vector<std::vector<std::optional<Eigen::VectorXd>>> distance(columns.size());
  double largest = 0;
  for (size_t c = 0; c < columns.size(); ++c) {
    heat[c] = reference && &columns[c] != reference && same_character(columns[c].set, reference->set);
    if (!heat[c]) continue;
    for (const std::string& row : options.rows) {
      std::optional<Eigen::VectorXd> d;
      if (has(columns[c], row) && has(*reference, row)) {
        d = distance_to_reference(columns[c].set, columns[c].path, row, reference->set, reference->path,
                                  options.heat_mode);
        largest = std::max(largest, d->cwiseAbs().maxCoeff());
      }
      distance[c].push_back(std::move(d));
    }
  }
  const double scale = options.heat_max_percent > 0 ? options.heat_max_percent : nice_ceiling(largest);

  SheetLayout layout;
  layout.title = options.title;
  for (size_t c = 0; c < columns.size(); ++c) {
    layout.column_headers.push_back(columns[c].label);
    if (heat[c]) layout.column_headers.push_back(columns[c].label + " vs " + reference->label);
  }
  layout.columns = static_cast<int>(layout.column_headers.size());
  layout.row_headers = options.rows;
  // Cells column by column (each set framed and its scene built once per
  // shape), then placed row-major.
  std::vector<std::vector<Image>> grid(options.rows.size(), std::vector<Image>(layout.column_headers.size()));
  std::vector<std::vector<std::string>> captions(options.rows.size(),
                                                 std::vector<std::string>(layout.column_headers.size()));
  size_t g = 0;
  for (size_t c = 0; c < columns.size(); ++c) {
    const SetCameras cameras = frame_set(columns[c].set.neutral, render);
    for (size_t r = 0; r < options.rows.size(); ++r) {
      if (!has(columns[c], options.rows[r])) continue;
      grid[r][g] = render_shape(columns[c].set, columns[c].path, options.rows[r], cameras, render.render).front();
      if (heat[c] && distance[c][r]) {
        const Eigen::MatrixXf colors = heat_colors(*distance[c][r], scale);
        grid[r][g + 1] =
            render_shape(columns[c].set, columns[c].path, options.rows[r], cameras, render.render, &colors).front();
        captions[r][g + 1] = max_caption(distance[c][r]->cwiseAbs().maxCoeff());
      }
    }
    g += heat[c] ? 2 : 1;
  }
  for (size_t r = 0; r < grid.size(); ++r)
    for (size_t k = 0; k < grid[r].size(); ++k) {
      layout.cells.push_back(std::move(grid[r][k]));
      layout.captions.push_back(captions[r][k]);
    }
  if (reference) {
    const bool any_caption =
        std::any_of(layout.captions.begin(), layout.captions.end(), [](const std::string& s) { return !s.empty(); });
    if (!any_caption) layout.captions.clear();
    layout.footer = color_bar(std::min(520, layout.columns * (render.render.width + kPad)), scale, reference->label,
                              kSheetBackground, options.heat_mode);
  } else {
    layout.captions.clear();
  }
  return compose_sheet(layout);
}

}  // namespace keysmith
