// keysmith suggest: which source expressions to sculpt first as examples.
#include <algorithm>
#include <cstdio>

#include "host/analysis/report.h"
#include "host/analysis/suggest.h"
#include "host/core/atomic_file.h"
#include "host/io/blendshape_io.h"
#include "host/io/pairs.h"
#include "host/io/regions.h"
#include "host/method/auto_regions.h"
#include "tools/cli.h"

namespace keysmith::cli {

namespace ks = keysmith;

int cmd_suggest(int argc, char** argv) {
  const Options o = parse(argc, argv, 2, command_spec("suggest"));
  if (!o.positional.empty()) throw UsageError("suggest takes no positional argument '" + o.positional[0] + "'");
  const std::string source_path = o.require("source");
  ks::SuggestOptions options;
  if (auto c = o.get_int("count", 1)) options.count = *c;
  options.mirror = !o.has("no-mirror");
  // As given, for the retarget line (retarget's --examples takes these names too).
  std::vector<std::string> have_given;
  if (auto have = o.get("have")) have_given = split_list(*have);
  options.have = have_given;
  const ks::BlendshapeSet source = ks::read_blendshape_set(source_path);
  // With a pairs file, only expressions the target has a shape name for; and
  // an example the artist has may go by its target name (eyeBlink_L).
  if (auto p = o.get("pairs"))
    for (const ks::NamePair& pair : ks::read_pairs(*p)) {
      if (source.find(pair.source) < 0) continue;
      options.candidates.push_back(pair.source);
      for (std::string& name : options.have)
        if (source.find(name) < 0 && (pair.target_label() == name ||
                                      std::find(pair.target.begin(), pair.target.end(), name) != pair.target.end()))
          name = pair.source;
    }
  ks::Regions regions;
  if (auto r = o.get("regions")) {
    regions = *r == "one" ? ks::single_region(source.triangle_count())
                          : ks::read_regions(*r, source.neutral.F, source.vertex_count());
  } else {
    // The automatic-region policy of retarget, over every source expression,
    // at suggest's own count.
    ks::AutoRegionOptions ro;
    ro.count = ks::kSuggestRegionCount;
    if (auto k = o.get_int("region-count", 1)) ro.count = *k;
    regions = ks::automatic_regions(source.neutral.V, source.neutral.F, ks::example_displacements(source, {}), ro);
  }
  const ks::SuggestionRanking ranking = ks::suggest_examples(source, source_path, regions, options);

  std::printf("examples to sculpt %s for %s (%d regions: %s%s)\n", options.have.empty() ? "first" : "next",
              source_path.c_str(), regions.count, regions.source.c_str(),
              options.mirror ? "; a one-sided pick is mirrored to the other side" : "");
  std::string list;
  for (const std::string& name : ranking.have) list += (list.empty() ? "" : ",") + name;
  if (!options.have.empty())
    std::printf("the examples you have (%s) leave %.2f%% unexplained\n", list.c_str(),
                100 * ranking.unexplained_by_have);
  std::printf("%4s  %-28s %-28s %s\n", "rank", "expression", "also covers (mirrored)", "unexplained");
  // The retarget line lists what the artist has (as given) and the picks.
  list.clear();
  for (const std::string& name : have_given) list += (list.empty() ? "" : ",") + name;
  for (size_t k = 0; k < ranking.picks.size(); ++k) {
    const ks::Suggestion& s = ranking.picks[k];
    std::printf("%4zu  %-28s %-28s %10.2f%%\n", k + 1, s.name.c_str(), s.mirrored.c_str(), 100 * s.unexplained);
    list += (list.empty() ? "" : ",") + s.name;
  }
  std::printf(
      "unexplained: mean over the expressions of the share of each one's displacement energy\n"
      "that retarget's bounded per-region blend of the picks so far leaves (a pick itself: 0)\n");
  std::printf("retarget --examples %s\n", list.c_str());

  if (auto report = o.get("report"))
    ks::write_text_atomically(*report, ks::suggestion_json(source_path, regions.count, options.mirror, ranking));
  return 0;
}

}  // namespace keysmith::cli
