// The options of a transfer or retarget job, in one table: each option's
// name, placeholder, help (its default filled in from include/keysmith/
// options.h), whether it changes the result, and how its text sets the typed
// request (include/keysmith/job.h). The command line's parser and help
// (tools/commands.cpp), the batch manifest's keys and list values, the
// fingerprint of what an output depends on and the job report's options are
// all made from it: an option is added here, and only here.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "host/batch/fingerprint.h"
#include "host/method/pipeline.h"
#include "keysmith/job.h"

namespace keysmith {

// What an option is about.
enum class OptionRole {
  result,  // changes the output's bytes: in the fingerprint
  output,  // where the output goes (--out, --report)
  part,    // which part of the shapes (--shard): in the resumable state's fingerprint only
  run,     // how the job runs, never what it writes (--batch, --threads, --device, --resume, --quiet)
};

// How its text is read.
enum class OptionKind {
  text,    // as given
  path,    // a file: the fingerprint hashes its contents; a manifest resolves it against its folder
  number,  // a finite number in range
  count,   // a whole number in range
  list,    // a,b,c (a manifest may give a list of strings)
  flag,    // no value
};

struct JobOption {
  std::string name;         // without the dashes
  std::string placeholder;  // "OUT.glb"; "" for a flag
  std::string help;         // lines split by '\n'; its default from options.h
  std::string retarget_help;  // retarget's help when it differs ("" the same)
  char short_name = '\0';
  bool retarget_only = false;
  OptionKind kind = OptionKind::text;
  OptionRole role = OptionRole::result;
  // Sets the request's field from the option's text ("" for a flag);
  // UsageError in the command line's wording ("--batch needs a whole number
  // from 1 to 1024, got '0'").
  void (*apply)(JobRequest&, const std::string&) = nullptr;
  // The request's value as text (for a flag "yes"/"no"): the fingerprint's
  // and the report's.
  std::string (*value)(const JobRequest&) = nullptr;
};

// The values of --regions that name no file: one region, or automatic ones.
inline bool is_region_keyword(const std::string& value) { return value == "one" || value == "auto"; }

// Every option of transfer and retarget, in the order their help lists them.
const std::vector<JobOption>& job_option_table();
// The options of `command` ("transfer" or "retarget").
std::vector<const JobOption*> job_options_of(const std::string& command);

// A request from options given as text: name -> value ("" for a flag). Each
// option is applied as the table says, then the checks that span options:
// --source, --target and --out given, --out a .glb or a folder, --correspondence
// with --markers, --shard with a .glb, not both --quiet and --verbose nor
// --mirror and --no-mirror, and --region-count or --soft-border without
// --regions meaning automatic regions. UsageError naming the option.
JobRequest plan_job(const std::string& command, const std::map<std::string, std::string>& given);

// The method's options (host/method/pipeline.h) for checked options: a
// transfer's (only, batch), and with `retarget` the retarget's own
// (examples, regions, region count, soft borders, pose space, mirror,
// weights). The one mapping of the typed options onto the method's, for the
// file jobs and the calls on sets in memory alike.
JobOptions method_options(const RetargetOptions& options, bool retarget);

// The checks of typed options, as the command line checks its own (ranges,
// choices, --correspondence with --markers), with the options named as the
// command line names them ("--pose-space needs a finite number from 0 to 1,
// got '2'") or as the API does ("pose_space needs a number from 0 to 1, got
// 2"). UsageError.
enum class OptionNames { command_line, api };
void check_options(const RetargetOptions& options, bool retarget, OptionNames names);

// Checks a request built in code as plan_job checks text (ranges, choices,
// combinations); UsageError naming the field.
void check_job(const JobRequest& request);

// What the output depends on (host/batch/fingerprint.h): the command, the
// library's own file, the backend that computes it (its name says which
// device), and each result option of the table (files by content). `state`
// adds the part (--shard): the resumable state's fingerprint.
Fingerprint job_fingerprint(const JobRequest& request, const std::string& backend, bool state);

// The options that differ from a default request, as a JSON object (flags
// as true): the report's "options".
std::string job_options_json(const JobRequest& request);

}  // namespace keysmith
