// Option values given as text (the command line, a batch manifest), read
// with the wording every such error has: "--samples needs a whole number from
// 1 to 8, got '9'" ("of at least lo" without an upper bound), a UsageError.
#pragma once

#include <limits>
#include <string>

namespace keysmith {

// `text`, the value (or a part of the value) of --`option`, as a whole number /
// a finite number in lo..hi; the whole text must be the number.
int parse_int(const std::string& option, const std::string& text, int lo, int hi = std::numeric_limits<int>::max());
double parse_number(const std::string& option, const std::string& text, double lo,
                    double hi = std::numeric_limits<double>::infinity());

// `text` safe to print as one line: newlines, tabs and other control
// characters (in file or shape names, say) escaped as \n, \t, \x1b, so a
// message can neither split over lines nor forge one.
std::string one_line(const std::string& text);

}  // namespace keysmith
