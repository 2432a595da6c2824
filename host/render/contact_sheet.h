// Sheets: many renders composed into one labelled image. A contact sheet
// shows every shape of one set in a grid; a comparison sheet has one row per
// expression and one column per version of it (source, plain transfer,
// retarget, the artist's shape), so the difference a method makes is visible
// at a glance, with optional heat-map columns against one of them.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "host/core/mesh.h"
#include "host/render/image.h"
#include "host/render/render_set.h"

namespace keysmith {

// The layout stage: a grid of equally sized cells with optional title,
// column headers (above), row headers (left), a caption under each cell and a
// footer (a colour bar) centred below. An empty image is a missing cell,
// drawn as a placeholder saying "not in this set".
struct SheetLayout {
  std::string title;
  std::vector<std::string> column_headers;  // empty, or one per column
  std::vector<std::string> row_headers;     // empty, or one per row
  int columns = 1;
  std::vector<Image> cells;           // row-major; all non-empty ones of one size
  std::vector<std::string> captions;  // empty, or one per cell
  Image footer;
};

Image compose_sheet(const SheetLayout& layout);

// Background and text colours of sheets (sRGB), shared with the colour bar.
inline constexpr Rgba kSheetBackground = {0.085f, 0.09f, 0.10f, 1.0f};

struct RenderedShape {
  std::string name;
  std::vector<Image> views;  // one per view, all of one size
  std::string caption;       // under the cell (one view) or after the name (several); may be empty
};

// Every shape of a set, already rendered. One view: a grid of `columns`
// cells captioned with the names. Several views: one row per shape (its name
// on the left), one column per view (its name on top). `footer` as in
// SheetLayout.
Image contact_sheet(const std::vector<RenderedShape>& shapes, const std::vector<View>& views, const std::string& title,
                    int columns, const Image& footer = {});

struct SheetColumn {
  std::string label;  // e.g. "source", "transfer", "retarget", "artist"
  std::string path;
  BlendshapeSet set;
};

struct ComparisonOptions {
  std::string title;              // above the sheet; may be empty
  SetRenderOptions render;        // its views: the first is used
  std::vector<std::string> rows;  // expression names
  // The label of the reference column. When set: after each column of the
  // same character (same vertices, same neutral), a heat-map column of its
  // distance to the reference's shapes.
  std::optional<std::string> heat_against;
  double heat_max_percent = 0;  // scale top; 0: nice_ceiling of the largest distance shown
  // HeatMode::split: the heat-map columns also tell short of the reference's
  // motion (cool) from beyond it (warm).
  HeatMode heat_mode = HeatMode::distance;
};

// One row per expression, one column per set (each framed from its own
// neutral, since source and target are different characters). A set without
// a row's expression gets a placeholder cell. Throws InputError when no
// column has a row's expression, std::invalid_argument when `heat_against`
// names no column.
Image comparison_sheet(const std::vector<SheetColumn>& columns, const ComparisonOptions& options);

}  // namespace keysmith
