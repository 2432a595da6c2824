// Renders, sheets, heat maps and visual diffs: known scenes have the
// expected silhouette, renders are deterministic whatever the thread count,
// a small fixture matches its committed golden images, and `keysmith diff`
// flags exactly the shapes that changed.
//
// Golden images: tests/golden/*.png. To regenerate them after an intended
// change of the renderer, run the tests with KEYSMITH_UPDATE_GOLDEN=1 (the
// golden tests then write the references and pass) and look at the new
// images before committing them (docs/rendering.md, "Golden images").
#include <gtest/gtest.h>

#include "tests/support/cli_runner.h"

#include <unistd.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>
#include <string>

#include "host/core/errors.h"
#include "host/core/mesh_ops.h"
#include "host/io/blendshape_io.h"
#include "host/render/contact_sheet.h"
#include "host/render/heat_map.h"
#include "host/render/image_diff.h"
#include "host/render/image_io.h"
#include "host/render/render.h"
#include "host/render/render_diff.h"
#include "host/render/render_set.h"
#include "tests/support/synthetic_face.h"

namespace fs = std::filesystem;
namespace ks = keysmith;

namespace {

const std::string kRoot = KEYSMITH_SOURCE_DIR;
const std::string kGolden = kRoot + "/tests/golden";

// Golden renders against their references. What legitimately differs between
// machines is floating-point detail: Embree picks AVX2 or AVX-512 code paths,
// the compiler may contract to FMA, libm's exp/pow differ in the last bit. That
// moves shading by well under one 8-bit level and can flip a primary sample at
// the silhouette, changing an edge pixel by up to 1/9 of the edge contrast. So
// a pixel counts as changed above 3/255 (ImageDiffOptions' default), and up to
// 0.5% of the pixels may change (46 of a 96x96 image: a fraction of the ~300
// silhouette pixels), with an RMSE under 0.005. A real change of the renderer
// (light, material, framing, normals) moves thousands of pixels.
constexpr double kGoldenChangedShare = 0.005;
constexpr double kGoldenRmse = 0.005;

// A small render: the tests keep to a few seconds on two cores.
ks::RenderOptions small_options(int size = 96) {
  ks::RenderOptions o;
  o.width = o.height = size;
  o.pixel_samples = 3;
  o.occlusion_samples = 2;
  return o;
}

// A camera at the origin looking down -Z, vertical field of view 2*atan(t).
ks::Camera origin_camera(double t, double aspect = 1.0) {
  ks::Camera c;
  c.tan_half_height = t;
  c.aspect = aspect;
  c.scene_diagonal = 1.0;
  return c;
}

// A UV sphere of radius r around c: `rings` x `segments` quads.
ks::Mesh uv_sphere(const Eigen::Vector3d& c, double r, int rings, int segments) {
  ks::Mesh m;
  m.V.resize(2 + (rings - 1) * segments, 3);
  m.V.row(0) = (c + Eigen::Vector3d(0, r, 0)).transpose();
  m.V.row(1) = (c - Eigen::Vector3d(0, r, 0)).transpose();
  for (int i = 1; i < rings; ++i)
    for (int j = 0; j < segments; ++j) {
      const double theta = std::numbers::pi * i / rings, phi = 2 * std::numbers::pi * j / segments;
      m.V.row(2 + (i - 1) * segments + j) =
          (c + r * Eigen::Vector3d(std::sin(theta) * std::cos(phi), std::cos(theta), std::sin(theta) * std::sin(phi)))
              .transpose();
    }
  auto at = [&](int i, int j) { return 2 + (i - 1) * segments + (j % segments); };
  std::vector<Eigen::Vector3i> tris;
  for (int j = 0; j < segments; ++j) {
    tris.emplace_back(0, at(1, j + 1), at(1, j));
    tris.emplace_back(1, at(rings - 1, j), at(rings - 1, j + 1));
  }
  for (int i = 1; i + 1 < rings; ++i)
    for (int j = 0; j < segments; ++j) {
      tris.emplace_back(at(i, j), at(i, j + 1), at(i + 1, j + 1));
      tris.emplace_back(at(i, j), at(i + 1, j + 1), at(i + 1, j));
    }
  m.F.resize(static_cast<Eigen::Index>(tris.size()), 3);
  for (size_t k = 0; k < tris.size(); ++k) m.F.row(static_cast<Eigen::Index>(k)) = tris[k].transpose();
  return m;
}

struct Silhouette {
  double coverage;  // mean alpha: the covered share of the image
  double cx, cy;    // alpha-weighted centre, in pixels
};

Silhouette silhouette(const ks::Image& image) {
  double sum = 0, sx = 0, sy = 0;
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x) {
      const double a = image.pixel(x, y)[3];
      sum += a, sx += a * (x + 0.5), sy += a * (y + 0.5);
    }
  return {sum / (image.width * image.height), sx / sum, sy / sum};
}

// The fixture of the golden and diff tests: the synthetic domed face with
// three local expressions.
ks::BlendshapeSet dome_set() {
  namespace kt = ks::testing;
  ks::BlendshapeSet set;
  set.neutral = kt::dome_grid(21);
  const Eigen::MatrixXd& V = set.neutral.V;
  set.names = {"browUp", "cheekPuff", "jawDown"};
  set.shapes = {V + kt::bump(V, 0.0, 0.55, 0.35, {0, 0.12, 0.05}), V + kt::bump(V, 0.5, -0.1, 0.3, {0.05, 0, 0.2}),
                V + kt::bump(V, 0.0, -0.7, 0.45, {0, -0.25, 0.05})};
  return set;
}

// Compares a fresh render with tests/golden/<name>.png, or writes the
// reference when KEYSMITH_UPDATE_GOLDEN=1.
void expect_matches_golden(const ks::Image& image, const std::string& name) {
  const std::string file = kGolden + "/" + name + ".png";
  if (const char* update = std::getenv("KEYSMITH_UPDATE_GOLDEN"); update && std::string(update) == "1") {
    fs::create_directories(kGolden);
    ks::write_png(image, file);
    std::cout << "[ golden ] wrote " << file << "\n";
    return;
  }
  ASSERT_TRUE(fs::exists(file)) << file << " is missing: run the tests once with KEYSMITH_UPDATE_GOLDEN=1";
  const ks::ImageDifference d = ks::image_difference(image, ks::read_image(file));
  EXPECT_LE(d.changed_share, kGoldenChangedShare) << name << ": " << d.changed_pixels << " pixels changed";
  EXPECT_LE(d.rmse, kGoldenRmse) << name;
}

class RenderCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("keysmith_render_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }

  using Run = keysmith::testing::CliRun;
  Run run(const std::string& args) const { return keysmith::testing::run_keysmith(args, dir_); }
  // Exit 2 and one `error:` line that names `what`.
  static void expect_bad_input(const Run& r, const std::string& what) {
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_NE(r.err.find(what), std::string::npos) << r.err;
  }
  // The line of `shape` in `keysmith diff` output.
  static std::string line_of(const std::string& out, const std::string& shape) {
    std::istringstream in(out);
    for (std::string line; std::getline(in, line);)
      if (line.rfind(shape + " ", 0) == 0) return line;
    return "";
  }

  fs::path dir_;
};

}  // namespace

// --- known scenes ----------------------------------------------------------

TEST(Render, PlaneAtKnownDistanceHasExpectedSquare) {
  // A fronto-parallel square of half-size h at distance d projects to a
  // square of half-size h / (d t) in normalised coordinates, exactly, centred
  // on the projection of its centre. Tolerance: 1% of the coverage and 0.25
  // pixel for the centre (jittered 3x3 samples estimate the partial coverage
  // of the ~4 x 48 edge pixels; the errors average out).
  const double d = 5, h = 1, t = 0.4, cx = 0.6, cy = -0.3;
  ks::Mesh plane;
  plane.V.resize(4, 3);
  plane.V << cx - h, cy - h, -d, cx + h, cy - h, -d, cx + h, cy + h, -d, cx - h, cy + h, -d;
  plane.F.resize(2, 3);
  plane.F << 0, 1, 2, 0, 2, 3;
  const ks::RenderOptions o = small_options();
  const ks::Image image = ks::render_views(plane.V, plane.F, {origin_camera(t)}, o).front();
  const Silhouette s = silhouette(image);
  const double half = h / (d * t);  // NDC half-size
  EXPECT_NEAR(s.coverage, half * half, 0.01 * half * half);
  EXPECT_NEAR(s.cx, (1 + cx / (d * t)) * o.width / 2, 0.25);
  EXPECT_NEAR(s.cy, (1 - cy / (d * t)) * o.height / 2, 0.25);
}

TEST(Render, SphereAtKnownDistanceHasExpectedDisc) {
  // A sphere of radius r at distance d, on the axis: its silhouette is a disc
  // of angular radius asin(r/d), i.e. of radius tan(asin(r/d)) / t in
  // normalised coordinates. Tolerance 2% of the coverage: a 64-segment
  // polygon has 0.3% less area than its circle, and 96 x 96 pixels resolve
  // the edge to a fraction of a pixel.
  const double d = 4, r = 1, t = 0.5;
  const ks::Mesh sphere = uv_sphere({0, 0, -d}, r, 32, 64);
  const ks::RenderOptions o = small_options();
  const ks::Image image = ks::render_views(sphere.V, sphere.F, {origin_camera(t)}, o).front();
  const Silhouette s = silhouette(image);
  const double rho = std::tan(std::asin(r / d)) / t;
  EXPECT_NEAR(s.coverage, std::numbers::pi * rho * rho / 4, 0.02 * std::numbers::pi * rho * rho / 4);
  EXPECT_NEAR(s.cx, o.width / 2.0, 0.25);
  EXPECT_NEAR(s.cy, o.height / 2.0, 0.25);
  // Lit from the upper left (the key light): the upper-left quarter is brighter.
  auto mean_red = [&](int x0, int y0) {
    double sum = 0;
    for (int y = y0; y < y0 + 12; ++y)
      for (int x = x0; x < x0 + 12; ++x) sum += image.pixel(x, y)[0];
    return sum / 144;
  };
  EXPECT_GT(mean_red(36, 36), mean_red(48, 48));
}

TEST(Render, BackgroundOnlyWhereNothingIsHit) {
  const ks::Mesh sphere = uv_sphere({0, 0, -4}, 1, 16, 32);
  const ks::Image image = ks::render_views(sphere.V, sphere.F, {origin_camera(0.5)}, small_options(32)).front();
  EXPECT_EQ(image.pixel(0, 0)[3], 0.0f);
  EXPECT_EQ(image.pixel(16, 16)[3], 1.0f);
}

// --- determinism -------------------------------------------------------------

TEST(Render, SameInputSamePixelsWhateverTheThreadCount) {
  const ks::BlendshapeSet set = dome_set();
  ks::SetRenderOptions o;
  o.render = small_options(80);
  o.views = {ks::View::front, ks::View::three_quarter};
  const ks::SetCameras cameras = ks::frame_set(set.neutral, o);
  auto render = [&](int threads) {
    ks::RenderOptions r = o.render;
    r.threads = threads;
    return ks::render_shape(set, "dome", "cheekPuff", cameras, r);
  };
  const std::vector<ks::Image> one = render(1), again = render(1), two = render(2), three = render(3);
  for (size_t v = 0; v < one.size(); ++v) {
    EXPECT_EQ(one[v].rgba, again[v].rgba) << "two renders of the same input differ";
    EXPECT_EQ(one[v].rgba, two[v].rgba) << "1 and 2 threads differ";
    EXPECT_EQ(one[v].rgba, three[v].rgba) << "1 and 3 threads differ";
  }
}

// --- framing -------------------------------------------------------------------

TEST(Render, FramingKeepsTheNeutralInsideTheMarginFromEveryView) {
  const ks::BlendshapeSet set = dome_set();
  for (ks::Facing facing : {ks::Facing::plus_z, ks::Facing::minus_z, ks::Facing::plus_x}) {
    ks::FramingOptions f;
    f.facing = facing;
    for (ks::View view : {ks::View::front, ks::View::three_quarter, ks::View::side}) {
      const ks::Camera c = ks::frame_view(set.neutral.V, view, 1.5, f);
      double extent = 0;
      for (Eigen::Index v = 0; v < set.neutral.V.rows(); ++v) {
        const Eigen::Vector3d q = set.neutral.V.row(v).transpose() - c.eye;
        const double depth = q.dot(c.forward);
        ASSERT_GT(depth, 0);
        extent = std::max({extent, std::abs(q.dot(c.right)) / (depth * c.tan_half_height * c.aspect),
                           std::abs(q.dot(c.up)) / (depth * c.tan_half_height)});
      }
      // The outermost vertex sits on the margin (within the recentring's slack).
      EXPECT_LE(extent, 1 - f.margin + 1e-9) << ks::view_name(view);
      EXPECT_GT(extent, 1 - f.margin - 0.05) << ks::view_name(view);
      if (view == ks::View::front)  // the eye is in front of the subject
        EXPECT_GT((c.eye - set.neutral.V.colwise().mean().transpose()).dot(ks::facing_direction(facing)), 0);
    }
  }
}

TEST(Render, SeamVerticesShareTheirNormal) {
  // The render's shading normals (mesh_ops' Seams::shared). A flat square cut
  // along x = 0 with the seam's vertices duplicated: every normal is +Z, as for
  // the uncut square.
  ks::Mesh m;
  m.V.resize(8, 3);
  m.V << -1, -1, 0, 0, -1, 0, 0, 1, 0, -1, 1, 0,  // left half
      0, -1, 0, 1, -1, 0, 1, 1, 0, 0, 1, 0;       // right half, seam copies first and last
  m.F.resize(4, 3);
  m.F << 0, 1, 2, 0, 2, 3, 4, 5, 6, 4, 6, 7;
  const Eigen::MatrixXd N = ks::vertex_normals(m.V, m.F, ks::Seams::shared);
  for (Eigen::Index v = 0; v < 8; ++v) EXPECT_NEAR((N.row(v) - Eigen::RowVector3d(0, 0, 1)).norm(), 0, 1e-12);
  // Sphere: area-weighted normals are radial to O(h^2).
  const ks::Mesh s = uv_sphere({0, 0, 0}, 1, 24, 48);
  const Eigen::MatrixXd NS = ks::vertex_normals(s.V, s.F, ks::Seams::shared);
  for (Eigen::Index v = 0; v < s.V.rows(); ++v) EXPECT_GT(NS.row(v).dot(s.V.row(v)), 0.999);
}

// --- golden images --------------------------------------------------------------

TEST(Render, GoldenImagesOfTheDomeFixture) {
  const ks::BlendshapeSet set = dome_set();
  ks::SetRenderOptions o;
  o.render = small_options();
  o.views = {ks::View::front, ks::View::three_quarter};
  const ks::SetCameras cameras = ks::frame_set(set.neutral, o);
  const std::vector<ks::Image> neutral = ks::render_shape(set, "dome", "neutral", cameras, o.render);
  expect_matches_golden(neutral[0], "dome_neutral_front");
  expect_matches_golden(neutral[1], "dome_neutral_three-quarter");
  expect_matches_golden(ks::render_shape(set, "dome", "jawDown", cameras, o.render)[1], "dome_jawDown_three-quarter");
  // A heat map: jawDown coloured by its distance to the neutral.
  const Eigen::VectorXd d = ks::vertex_distance_percent(set.shapes[2], set.neutral.V, 1.0);
  const Eigen::MatrixXf colors = ks::heat_colors(d, ks::nice_ceiling(d.maxCoeff()));
  expect_matches_golden(ks::render_shape(set, "dome", "jawDown", cameras, o.render, &colors)[0],
                        "dome_jawDown_heat_front");
}

// --- metrics and heat maps ---------------------------------------------------------

TEST(ImageDiff, MetricsOfKnownDifferences) {
  ks::Image a(10, 10, {0.5f, 0.5f, 0.5f, 1});
  ks::ImageDifference same = ks::image_difference(a, a);
  EXPECT_EQ(same.rmse, 0);
  EXPECT_EQ(same.changed_share, 0);
  ks::Image b = a;
  b.pixel(3, 4)[0] = 1.0f;              // one pixel, red up by 0.5
  b.pixel(5, 5)[1] = 0.5f + 1 / 255.f;  // one level: below the tolerance
  const ks::ImageDifference d = ks::image_difference(a, b);
  EXPECT_NEAR(d.rmse, std::sqrt((0.25 + std::pow(1 / 255.0, 2)) / 300), 1e-7);
  EXPECT_EQ(d.changed_pixels, 1);
  EXPECT_DOUBLE_EQ(d.changed_share, 0.01);
  EXPECT_NEAR(d.max_difference, 0.5, 1e-7);
  EXPECT_GT(d.image.pixel(3, 4)[0], d.image.pixel(0, 0)[0]);  // the changed pixel shows
  EXPECT_THROW(ks::image_difference(a, ks::Image(5, 5, {0, 0, 0, 1})), std::invalid_argument);
}

TEST(HeatMap, DistancesScaleAndColours) {
  Eigen::MatrixXd X(2, 3), R(2, 3);
  X << 0, 0, 0, 3, 4, 0;
  R.setZero();
  const Eigen::VectorXd d = ks::vertex_distance_percent(X, R, 10.0);
  EXPECT_DOUBLE_EQ(d(0), 0);
  EXPECT_DOUBLE_EQ(d(1), 50);  // 5 units of a 10-unit diagonal
  EXPECT_DOUBLE_EQ(ks::nice_ceiling(0.79), 1);
  EXPECT_DOUBLE_EQ(ks::nice_ceiling(1.2), 2);
  EXPECT_DOUBLE_EQ(ks::nice_ceiling(2.2), 2.5);
  EXPECT_DOUBLE_EQ(ks::nice_ceiling(0.03), 0.05);
  EXPECT_DOUBLE_EQ(ks::nice_ceiling(5), 5);
  // Zero is the renderer's clay, so a matching vertex looks like a plain render.
  const ks::Rgba zero = ks::heat_color(0), clay = ks::RenderOptions().albedo;
  for (int c = 0; c < 3; ++c) EXPECT_FLOAT_EQ(zero[c], clay[c]);
  EXPECT_EQ(ks::heat_color(2.0), ks::heat_color(1.0));  // clamped above the scale
}

// Split maps: a vertex the shape moves 1 where the reference moves 3 is short
// (negative, cool), one moved 3 where the reference moves 1 is beyond (warm),
// both 2 units off; a vertex that matches is 0 and clay. The split colour
// bar runs from the cool ramp's top on the left to the warm one's on the right.
TEST(HeatMap, SplitMapsTellShortOfTheReferenceFromBeyondIt) {
  Eigen::MatrixXd neutral = Eigen::MatrixXd::Zero(3, 3), X = neutral, R = neutral;
  X(0, 1) = 1;
  R(0, 1) = 3;
  X(1, 1) = 3;
  R(1, 1) = 1;
  X(2, 1) = R(2, 1) = 2;
  const Eigen::VectorXd d = ks::signed_distance_percent(X, neutral, R, neutral, 10.0);
  EXPECT_DOUBLE_EQ(d(0), -20);  // 2 units of a 10-unit diagonal, short
  EXPECT_DOUBLE_EQ(d(1), 20);   // beyond
  EXPECT_DOUBLE_EQ(d(2), 0);
  const Eigen::VectorXd unsigned_distance = ks::vertex_distance_percent(X, R, 10.0);
  EXPECT_TRUE(d.cwiseAbs().isApprox(unsigned_distance));

  const Eigen::MatrixXf colors = ks::heat_colors(d, 20);
  EXPECT_GT(colors(0, 2), colors(0, 0));  // cool: more blue than red
  EXPECT_GT(colors(1, 0), colors(1, 2));  // warm: more red than blue
  const ks::Rgba clay = ks::RenderOptions().albedo, cool_zero = ks::cool_color(0);
  for (int c = 0; c < 3; ++c) {
    EXPECT_FLOAT_EQ(colors(2, c), clay[c]);
    EXPECT_FLOAT_EQ(cool_zero[c], clay[c]);  // both scales meet at a plain render
  }

  const ks::Rgba background{0, 0, 0, 1};
  const ks::Image bar = ks::color_bar(300, 2, "ref", background, ks::HeatMode::split);
  const int y = 12;  // inside the bar's strip (rows 8..19)
  const float* left = bar.pixel(26, y);
  const float* middle = bar.pixel(150, y);
  const float* right = bar.pixel(273, y);
  EXPECT_GT(left[2], left[0]);
  EXPECT_GT(right[0], right[2]);
  // The middle pixel lies 0.004 of the scale from 0: within 0.01 of clay on
  // the warm ramp's first segment (slope below 1.5 per unit).
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(middle[c], clay[c], 0.01) << c;
}

TEST(Sheet, LayoutHasRoomForEveryCellAndLabel) {
  ks::SheetLayout layout;
  layout.title = "title";
  layout.columns = 2;
  layout.column_headers = {"a", "b"};
  layout.row_headers = {"row one", "row two"};
  layout.cells = {ks::Image(40, 30, {1, 1, 1, 1}), ks::Image(), ks::Image(40, 30, {1, 1, 1, 1}),
                  ks::Image(40, 30, {1, 1, 1, 1})};
  const ks::Image sheet = ks::compose_sheet(layout);
  EXPECT_GE(sheet.width, 2 * 40);
  EXPECT_GE(sheet.height, 2 * 30 + 34 + 24);
  int white = 0;
  for (size_t i = 0; i < sheet.rgba.size(); i += 4) white += sheet.rgba[i] == 1.0f;
  EXPECT_EQ(white, 3 * 40 * 30) << "three cells pasted, the missing one a placeholder";
}

// A pairs file lines up characters of other names: a source expression is
// also known by its result's name, and a split pair's halves add up under the
// source's name, so that a sheet row or a heat map finds the same expression
// in every file.
TEST(Sheet, PairedNamesGiveEveryFileTheResultNames) {
  ks::BlendshapeSet set = dome_set();  // browUp, cheekPuff, jawDown
  const Eigen::MatrixXd& V = set.neutral.V;
  set.names.push_back("cheekPuff_L");  // the halves of a split shape
  set.shapes.push_back(V + ks::testing::bump(V, 0.5, -0.1, 0.3, {0.05, 0, 0.2}));
  set.names.push_back("cheekPuff_R");
  set.shapes.push_back(V + ks::testing::bump(V, -0.5, -0.1, 0.3, {-0.05, 0, 0.2}));
  const auto pair = [](std::string source, std::vector<std::string> target) {
    ks::NamePair p;
    p.source = std::move(source);
    p.target = std::move(target);
    return p;
  };
  const std::vector<ks::NamePair> pairs = {
      pair("jawDown", {"jawOpen"}),                  // the source's name: the result's name added
      pair("puff", {"cheekPuff_L", "cheekPuff_R"}),  // split: the halves added up as "puff"
      pair("browUp", {"browUp"}),                    // already there: nothing added
      pair("wink", {"wink_L", "wink_R"}),            // neither the halves nor the source: nothing
  };
  const std::vector<std::string> added = ks::add_paired_names(set, pairs);
  EXPECT_EQ(added, (std::vector<std::string>{"jawOpen", "puff"}));
  ASSERT_EQ(set.shape_count(), 7);
  EXPECT_EQ(set.shapes[static_cast<size_t>(set.find("jawOpen"))], set.shapes[static_cast<size_t>(set.find("jawDown"))]);
  const Eigen::MatrixXd sum = set.shapes[static_cast<size_t>(set.find("cheekPuff_L"))] +
                              set.shapes[static_cast<size_t>(set.find("cheekPuff_R"))] - V;
  EXPECT_LT((set.shapes[static_cast<size_t>(set.find("puff"))] - sum).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_TRUE(ks::add_paired_names(set, pairs).empty()) << "a second call adds nothing";
}

// --- diff ---------------------------------------------------------------------

TEST(RenderDiff, SetAgainstItselfIsZero) {
  const ks::BlendshapeSet set = dome_set();
  ks::SetDiffOptions o;
  o.render.render = small_options(48);
  const ks::SetDiff d = ks::diff_sets(set, "a", set, "b", o);
  ASSERT_EQ(d.shapes.size(), 4u);  // the neutral and three shapes
  for (const ks::ShapeDiff& s : d.shapes) {
    EXPECT_EQ(s.rmse, 0) << s.name;
    EXPECT_EQ(s.changed_share, 0) << s.name;
    EXPECT_EQ(s.max_vertex_distance, 0) << s.name;
  }
  EXPECT_FALSE(d.differs());
}

TEST(RenderDiff, FlagsTheOneChangedShapeAlone) {
  const ks::BlendshapeSet a = dome_set();
  ks::BlendshapeSet b = a;
  b.shapes[1] += ks::testing::bump(a.neutral.V, 0.5, -0.1, 0.25, {0, 0, 0.06});  // cheekPuff puffs more
  ks::SetDiffOptions o;
  o.render.render = small_options(48);
  const ks::SetDiff d = ks::diff_sets(a, "a", b, "b", o);
  EXPECT_EQ(d.over_threshold(), 1);
  for (const ks::ShapeDiff& s : d.shapes) EXPECT_EQ(s.over_threshold, s.name == "cheekPuff") << s.name;
  EXPECT_NEAR(d.shapes[2].max_vertex_percent, 100 * 0.06 / d.diagonal, 1e-3);
}

TEST_F(RenderCli, DiffCommandExitsZeroForTheSameSetAndFourForAChangedShape) {
  const ks::BlendshapeSet a = dome_set();
  ks::BlendshapeSet b = a;
  b.shapes[2] += ks::testing::bump(a.neutral.V, 0.0, -0.7, 0.3, {0, -0.08, 0});  // jawDown opens further
  ks::write_glb(a, path("a.glb"));
  ks::write_glb(b, path("b.glb"));

  const Run same = run("diff " + path("a.glb") + " " + path("a.glb") + " --size 48x48");
  EXPECT_EQ(same.code, 0) << same.out << same.err;
  EXPECT_NE(line_of(same.out, "jawDown").find("same"), std::string::npos) << same.out;

  const Run changed = run("diff " + path("a.glb") + " " + path("b.glb") + " --size 48x48 --out " + path("diffs"));
  EXPECT_EQ(changed.code, 4) << changed.out << changed.err;
  EXPECT_NE(line_of(changed.out, "jawDown").find("DIFFERS"), std::string::npos) << changed.out;
  for (const std::string name : {"neutral", "browUp", "cheekPuff"})
    EXPECT_NE(line_of(changed.out, name).find("same"), std::string::npos) << changed.out;
  EXPECT_TRUE(fs::exists(path("diffs/jawDown_front_diff.png")));
  EXPECT_FALSE(fs::exists(path("diffs/browUp_front_diff.png")));  // nothing changed there
}

// --- the commands and bad input ------------------------------------------------------

TEST_F(RenderCli, RenderCommandWritesImagesHeatMapsAndASheet) {
  ks::write_glb(dome_set(), path("a.glb"));
  const Run r = run("render " + path("a.glb") + " --out " + path("out") +
                    " --shapes neutral,jawDown --views front,side --size 40x32 --sheet --exr");
  ASSERT_EQ(r.code, 0) << r.err;
  for (const std::string f : {"neutral_front.png", "neutral_side.png", "jawDown_front.exr", "sheet.png"})
    EXPECT_TRUE(fs::exists(path("out/" + f))) << f;
  const ks::Image front = ks::read_image(path("out/jawDown_front.png"));
  EXPECT_EQ(front.width, 40);
  EXPECT_EQ(front.height, 32);

  const Run heat = run("render " + path("a.glb") + " --out " + path("heat") +
                       " --shapes jawDown --size 48x48 --reference " + path("a.glb"));
  ASSERT_EQ(heat.code, 0) << heat.err;
  EXPECT_TRUE(fs::exists(path("heat/jawDown_front_heat.png")));
  EXPECT_GT(ks::read_image(path("heat/jawDown_front_heat.png")).height, 48) << "a colour bar below the render";

  // Split against a reference whose jaw opens further: the shape falls short
  // of it, so the split map is cool where the plain one is warm.
  ks::BlendshapeSet further = dome_set();
  further.shapes[2] += ks::testing::bump(further.neutral.V, 0.0, -0.7, 0.3, {0, -0.08, 0});
  ks::write_glb(further, path("further.glb"));
  auto blue_over_red = [&](const std::string& dir, const std::string& flags) {
    const Run split = run("render " + path("a.glb") + " --out " + path(dir) +
                          " --shapes jawDown --size 48x48 --reference " + path("further.glb") + flags);
    EXPECT_EQ(split.code, 0) << split.err;
    const ks::Image image = ks::read_image(path(dir + "/jawDown_front_heat.png"));
    double sum = 0;
    for (int y = 0; y < 48; ++y)  // the render, not the colour bar below it
      for (int x = 0; x < 48; ++x) sum += image.pixel(x, y)[2] - image.pixel(x, y)[0];
    return sum;
  };
  const double plain = blue_over_red("plain", ""), split = blue_over_red("split", " --heat-split");
  EXPECT_GT(split, plain + 1.0) << "short vertices are drawn in the cool scale";
}

TEST_F(RenderCli, PairsLineUpFilesOfOtherNames) {
  // A source of its own names, a result named as retarget names it (a split
  // pair under the source's name) and an artist's set that splits cheekPuff
  // into halves, as ICT does.
  ks::BlendshapeSet source = dome_set();
  source.names = {"browRaise", "puff", "jawDrop"};
  ks::write_glb(source, path("src.glb"));
  ks::BlendshapeSet result = dome_set();
  result.names = {"browUp", "puff", "jawDown"};
  ks::write_glb(result, path("result.glb"));
  ks::BlendshapeSet artist = dome_set();
  const Eigen::MatrixXd& V = artist.neutral.V;
  artist.names = {"browUp", "cheekPuff_L", "jawDown", "cheekPuff_R"};
  artist.shapes.push_back(V + ks::testing::bump(V, -0.5, -0.1, 0.3, {-0.05, 0, 0.2}));
  ks::write_glb(artist, path("artist.glb"));
  std::ofstream(path("pairs.tsv")) << "browRaise\tbrowUp\npuff\tcheekPuff_L+cheekPuff_R\njawDrop\tjawDown\n";

  // The artist's split shape is no "puff" without the pairs; with them every
  // row (the pairs' result names) is in every column.
  const std::string columns = " --columns src=" + path("src.glb") + ",result=" + path("result.glb") +
                              ",artist=" + path("artist.glb") + " --size 32x32";
  const Run plain = run("render " + path("result.glb") + " --out " + path("plain") + " --shapes puff --size 32x32" +
                        " --reference " + path("artist.glb"));
  expect_bad_input(plain, "artist.glb");
  const Run paired =
      run("sheet" + columns + " --pairs " + path("pairs.tsv") + " --heat artist --out " + path("paired.png"));
  ASSERT_EQ(paired.code, 0) << paired.err;
  EXPECT_NE(paired.out.find("3 rows x 3 sets"), std::string::npos) << paired.out;
  const ks::Image sheet = ks::read_image(path("paired.png"));
  const Run unpaired =
      run("sheet" + columns + " --rows browUp,puff,jawDown --heat artist --out " + path("unpaired.png"));
  ASSERT_EQ(unpaired.code, 0) << unpaired.err;
  // Without the pairs, src has none of the rows and artist lacks puff: cells
  // become placeholders, and the sheet has less of the clay colour.
  const auto bright = [](const ks::Image& image) {
    double sum = 0;
    for (size_t i = 0; i < image.rgba.size(); i += 4) sum += image.rgba[i] > 0.5f;
    return sum;
  };
  EXPECT_GT(bright(sheet), 1.5 * bright(ks::read_image(path("unpaired.png"))));

  const Run heat = run("render " + path("result.glb") + " --out " + path("heat") + " --shapes puff --size 32x32" +
                       " --reference " + path("artist.glb") + " --pairs " + path("pairs.tsv"));
  EXPECT_EQ(heat.code, 0) << heat.err;
  EXPECT_TRUE(fs::exists(path("heat/puff_front_heat.png")));
  EXPECT_EQ(run("render " + path("result.glb") + " --out " + path("o") + " --pairs " + path("pairs.tsv")).code, 1)
      << "--pairs needs --reference";
}

TEST_F(RenderCli, BadInputGetsOneErrorLine) {
  ks::write_glb(dome_set(), path("a.glb"));
  // A shape that is not there: the message names the file and the shape.
  Run r = run("render " + path("a.glb") + " --out " + path("out") + " --shapes jawDown,smile");
  expect_bad_input(r, "a.glb");
  EXPECT_NE(r.err.find("'smile'"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(path("out"))) << "nothing written before the names are checked";
  // An empty mesh (vertices, no triangles).
  fs::create_directories(path("empty"));
  std::ofstream(path("empty/Neutral.obj")) << "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
  expect_bad_input(run("render " + path("empty") + " --out " + path("out")), "empty");
  // An output folder that cannot be made: under a regular file.
  std::ofstream(path("file.txt")) << "x";
  expect_bad_input(run("render " + path("a.glb") + " --out " + path("file.txt/sub") + " --size 16x16"), "file.txt/sub");
  expect_bad_input(run("diff " + path("a.glb") + " " + path("a.glb") + " --out " + path("file.txt/sub")),
                   "file.txt/sub");
  // Sets of different vertices cannot be diffed.
  ks::write_glb(ks::BlendshapeSet{uv_sphere({0, 0, 0}, 1, 4, 8), {}, {}}, path("sphere.glb"));
  expect_bad_input(run("diff " + path("a.glb") + " " + path("sphere.glb")), "sphere.glb");
  // A sheet row no column has.
  expect_bad_input(run("sheet --columns a=" + path("a.glb") + " --rows nothing --out " + path("s.png")), "nothing");
  // Library: an empty mesh is a misuse of render_views.
  EXPECT_THROW(ks::render_views(Eigen::MatrixXd(0, 3), Eigen::MatrixXi(0, 3), {origin_camera(0.5)}, small_options()),
               std::invalid_argument);
  EXPECT_THROW(ks::write_png(ks::Image(4, 4, {0, 0, 0, 1}), path("missing/x.png")), ks::InputError);
}

TEST_F(RenderCli, UsageErrorsExitOne) {
  ks::write_glb(dome_set(), path("a.glb"));
  EXPECT_EQ(run("render " + path("a.glb") + " --out " + path("o") + " --views top").code, 1);
  EXPECT_EQ(run("sheet --columns nolabel --out " + path("s.png")).code, 1);
  EXPECT_EQ(run("render " + path("a.glb") + " --out " + path("o") + " --heat-split").code, 1);  // needs --reference
  EXPECT_EQ(run("sheet --columns a=" + path("a.glb") + " --out " + path("s.png") + " --heat-split").code, 1);
}

// --- backends ------------------------------------------------------------------------

TEST_F(RenderCli, VulkanAndCpuResultsRenderAlike) {
  // The bundled example retargeted on both backends: float on the GPU,
  // double on the CPU. Their renders must agree within the diff threshold
  // (SetDiffOptions::threshold, why there).
  const std::string example = kRoot + "/examples/ict_face";
  const std::string job = "retarget --source " + example + "/source.glb --target " + example +
                          "/target.glb --only mouthFunnel,mouthSmile_R,eyeBlink_R,jawLeft --backend ";
  const Run vk = run(job + "vulkan --out " + path("vulkan.glb"));
  if (vk.code == 5) GTEST_SKIP() << "no Vulkan device: " << vk.err;
  ASSERT_EQ(vk.code, 0) << vk.err;
  ASSERT_EQ(run(job + "cpu --out " + path("cpu.glb")).code, 0);
  ks::SetDiffOptions o;
  o.render.render = small_options(96);
  o.render.views = {ks::View::front, ks::View::three_quarter};
  const ks::SetDiff d =
      ks::diff_sets(ks::read_gltf(path("cpu.glb")), "cpu.glb", ks::read_gltf(path("vulkan.glb")), "vulkan.glb", o);
  EXPECT_EQ(d.shapes.size(), 5u);
  for (const ks::ShapeDiff& s : d.shapes) {
    EXPECT_FALSE(s.over_threshold) << s.name << ": " << 100 * s.changed_share << "% of pixels changed";
    EXPECT_LT(s.max_vertex_percent, 1e-3) << s.name;
  }
}
