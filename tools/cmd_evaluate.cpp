// keysmith evaluate: error of a result against the artist's shapes.
#include <algorithm>
#include <cstdio>
#include <optional>

#include "host/analysis/evaluate.h"
#include "host/analysis/report.h"
#include "host/core/atomic_file.h"
#include "host/io/blendshape_io.h"
#include "host/io/pairs.h"
#include "host/io/regions.h"
#include "tools/cli.h"

namespace keysmith::cli {

namespace ks = keysmith;

namespace {

// The shape of that name in `base`, or null (no baseline, or not in it).
const ks::ShapeScore* shape_named(const std::optional<ks::Evaluation>& base, const std::string& name) {
  if (!base) return nullptr;
  for (const auto& s : base->shapes)
    if (s.name == name) return &s;
  return nullptr;
}

// The lines under the shape table: the means over other vertex sets, the
// spikes, and with a baseline the shapes more than 10% worse than it.
void print_summary(const ks::Evaluation& ev, const std::optional<ks::Evaluation>& base) {
  // The same mean over a set the result cannot change
  // (ShapeScore::reference_moving_mean).
  std::printf("mean over the vertices the reference moves: %.4f%%", ev.mean_of_reference_moving_means());
  if (base) std::printf(" (baseline %.4f%%)", base->mean_of_reference_moving_means());
  std::printf("\n");
  // Over all vertices: the relative L2 error, and after each shape's best
  // scale (ShapeScore::relative_l2, best_scale, scaled_relative_l2).
  std::printf("relative L2 error over all vertices: mean %.4f%%, pooled %.4f%%", ev.mean_relative_l2(),
              ev.pooled_relative_l2());
  if (base) std::printf(" (baseline %.4f%%, %.4f%%)", base->mean_relative_l2(), base->pooled_relative_l2());
  std::printf("\n");
  std::printf("after each shape's best scale: mean %.4f%%, scale %.4f", ev.mean_scaled_relative_l2(),
              ev.mean_best_scale());
  if (base) std::printf(" (baseline %.4f%%, %.4f)", base->mean_scaled_relative_l2(), base->mean_best_scale());
  std::printf("\n");
  // Drift: what the mean over moving vertices cannot see (ShapeScore::drift).
  std::printf("drift of the vertices the reference holds still: mean %.4f%%", ev.mean_drift());
  if (base) std::printf(" (baseline %.4f%%)", base->mean_drift());
  std::printf("\n");
  // Spikes show in every table: the worst vertex, and the shapes that have
  // vertices more than kFarVertexPercent off ("far" above).
  std::printf("worst vertex %.4f%% (%s); %d of %d shapes have vertices more than %g%% of the diagonal off\n",
              ev.worst_vertex(), ev.worst_shape().c_str(), ev.far_shape_count(), ev.scored_count(),
              ks::kFarVertexPercent);
  // How the far vertices are off ("short" above): short of the artist's
  // motion (an example would carry it), or beyond it (a spike of the solve, or
  // a source that moves more than the target's artist).
  if (ev.far_vertex_count() > 0)
    std::printf(
        "of their %d far vertices, %d move less than the artist's (motion the result lacks) and %d farther "
        "(overshoot)\n",
        ev.far_vertex_count(), ev.far_short_count(), ev.far_vertex_count() - ev.far_short_count());
  if (base) {
    // The shapes the result makes worse than the baseline: a method that
    // wins on the mean may still lose on a shape an artist looks at.
    // The same on the mean where the reference moves, which a result cannot
    // lower by moving more vertices slightly (ShapeScore::reference_moving_mean).
    for (const auto& [score, where] :
         {std::pair{&ks::ShapeScore::mean, ""},
          std::pair{&ks::ShapeScore::reference_moving_mean, " where the reference moves"}}) {
      const auto worse = ks::shapes_worse_than(ev, *base, 1.1, score);
      std::printf("%zu of %d shapes more than 10%% worse than the baseline%s%s", worse.size(), ev.scored_count(), where,
                  worse.empty() ? "" : ":");
      for (size_t k = 0; k < worse.size(); ++k)
        std::printf("%s %s %.2fx", k ? "," : "", worse[k].first.c_str(), worse[k].second);
      std::printf("\n");
    }
  }
}

void print_region_table(const ks::Evaluation& ev, const std::optional<ks::Evaluation>& base,
                        const ks::Regions& regions) {
  std::printf("\nper region (%s): mean over shapes of the mean error over the region's moving vertices\n",
              regions.source.c_str());
  std::printf("%6s %7s %8s%s\n", "region", "shapes", "mean", base ? "  baseline" : "");
  for (const ks::RegionSummary& r : ev.regions) {
    std::printf("%6d %7d %8.4f", r.region, r.shapes, r.mean);
    if (base) std::printf("  %8.4f", base->regions[static_cast<size_t>(r.region)].mean);
    std::printf("\n");
  }
}

void print_contact_table(const ks::Evaluation& ev, const std::optional<ks::Evaluation>& base) {
  std::printf(
      "\ncontact gaps: mean distance between the contact pairs, %% of the diagonal "
      "(difference > 0: open where the artist closed)\n");
  std::printf("%-24s %-8s %5s %8s %9s %10s%s\n", "shape", "kind", "pairs", "result", "reference", "difference",
              base ? "  baseline difference" : "");
  for (const ks::ShapeScore& s : ev.shapes) {
    if (!s.contact) continue;
    const ks::ContactGap& c = *s.contact;
    std::printf("%-24s %-8s %5zu", s.name.c_str(), c.kind.c_str(), c.pairs.size());
    if (!c.measured) {
      std::printf("  no contact in the reference shape\n");
      continue;
    }
    std::printf(" %8.4f %9.4f %10.4f", c.result, c.reference, c.gap());
    if (const ks::ShapeScore* b = shape_named(base, s.name); b && b->contact && b->contact->measured)
      std::printf("  %19.4f", b->contact->gap());
    std::printf("\n");
  }
}

}  // namespace

int cmd_evaluate(int argc, char** argv) {
  const Options o = parse(argc, argv, 2, command_spec("evaluate"));
  if (!o.positional.empty()) throw UsageError("evaluate takes no positional argument '" + o.positional[0] + "'");
  const std::string result_path = o.require("result"), reference_path = o.require("reference");
  const ks::BlendshapeSet reference = ks::read_blendshape_set(reference_path);
  std::optional<std::vector<ks::NamePair>> pairs;
  if (auto p = o.get("pairs")) pairs = ks::read_pairs(*p);
  ks::EvaluateOptions options;
  if (auto training = o.get("training")) options.exclude = ks::read_blendshape_set(*training).names;
  if (auto exclude = o.get("exclude"))
    for (const std::string& name : split_list(*exclude)) options.exclude.push_back(name);
  if (auto t = o.get_number("moving-threshold", 0.0)) options.moving_threshold = *t;
  std::optional<ks::Regions> regions;
  if (auto r = o.get("regions")) {
    regions = ks::read_regions(*r, reference.neutral.F, reference.vertex_count());
    options.regions = &*regions;
  }
  if (auto b = o.get("blink-shapes")) options.blink_shapes = split_list(*b);
  if (auto c = o.get("closing-shapes")) options.closing_shapes = split_list(*c);
  if (auto c = o.get("combinations")) options.combinations = *c == "none" ? std::vector<std::string>{} : split_list(*c);
  if (auto c = o.get("contacts")) {
    options.contacts = ks::read_contacts(*c, reference.vertex_count());
    options.contacts_only = true;
  }

  const ks::Evaluation ev =
      ks::evaluate(ks::read_blendshape_set(result_path), result_path, reference, reference_path, pairs, options);
  std::optional<ks::Evaluation> base;
  if (auto b = o.get("baseline")) {
    // The baseline is measured on the very pairs found for the result, so the
    // two gaps compare like with like (and the search runs once per shape).
    ks::EvaluateOptions base_options = options;
    for (const ks::ShapeScore& s : ev.shapes)
      if (s.contact) base_options.contacts.emplace(s.reference, s.contact->pairs);
    base = ks::evaluate(ks::read_blendshape_set(*b), *b, reference, reference_path, pairs, base_options);
  }

  std::printf("error against %s, %% of its bounding-box diagonal (%.6g), over vertices moving > %.3g%%\n",
              reference_path.c_str(), ev.diagonal, 100 * ev.moving_threshold);
  std::printf("%-24s %7s %8s %8s %8s %7s %7s %7s %8s%s\n", "shape", "moving", "mean", "p95", "max", "flipped", "far",
              "short", "drift", base ? "  baseline mean" : "");
  auto print_row = [&](const ks::ShapeScore& s) {
    std::printf("%-24s %7d %8.4f %8.4f %8.4f %7d %7d %7d %8.4f", s.name.c_str(), s.moving, s.mean, s.p95, s.max,
                s.flipped, s.far, s.far_short, s.drift);
    if (const ks::ShapeScore* b = shape_named(base, s.name)) std::printf("  %13.4f", b->mean);
    std::printf("\n");
  };
  for (const ks::ShapeScore& s : ev.shapes)
    if (!s.combination) print_row(s);
  // scripts/fidelity.sh reads fields 4 and 5 of this line: keep them the
  // count and the mean.
  std::printf("%-24s %7d %8.4f", "mean over shapes", ev.scored_count(), ev.mean_of_means());
  if (base) std::printf("  %64.4f", base->mean_of_means());
  std::printf("\n");
  print_summary(ev, base);
  if (ev.scored_count() < static_cast<int>(ev.shapes.size())) {
    std::printf("combinations (displacements added; not in the mean):\n");
    for (const ks::ShapeScore& s : ev.shapes)
      if (s.combination) print_row(s);
  }
  for (const std::string& name : ev.unmatched)
    std::fprintf(stderr, "note: no reference shape for '%s'\n", name.c_str());
  for (const std::string& name : ev.unmatched_combinations)
    std::fprintf(stderr, "note: combination '%s' has a part missing from the result or the reference\n", name.c_str());

  if (regions) print_region_table(ev, base, *regions);

  if (std::any_of(ev.shapes.begin(), ev.shapes.end(), [](const ks::ShapeScore& s) { return s.contact.has_value(); }))
    print_contact_table(ev, base);
  for (const std::string& key : ev.unused_contacts)
    std::fprintf(stderr, "note: contact pairs for '%s' match no scored shape\n", key.c_str());

  if (auto report = o.get("report"))
    ks::write_text_atomically(*report, ks::evaluation_json(ev, base ? &*base : nullptr, regions ? &*regions : nullptr));
  return 0;
}

}  // namespace keysmith::cli
