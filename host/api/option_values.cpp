// Option values as the command line and manifests give them (host/api/option_values.h).
#include "host/api/option_values.h"

#include <cmath>
#include <limits>
#include <sstream>

#include "host/core/errors.h"

namespace keysmith {

namespace {

// "--option needs <what> from lo to hi, got 'text'", or "of at least lo"
// when there is no upper bound.
template <class T>
UsageError out_of_range(const std::string& option, const std::string& text, const char* what, T lo, T hi,
                        bool bounded) {
  std::ostringstream message;
  message << "--" << option << " needs " << what;
  if (bounded)
    message << " from " << lo << " to " << hi;
  else
    message << " of at least " << lo;
  message << ", got '" << text << "'";
  return UsageError(message.str());
}

}  // namespace

std::string one_line(const std::string& text) {
  static const char* hex = "0123456789abcdef";
  std::string out;
  out.reserve(text.size());
  for (const char ch : text) {
    const auto c = static_cast<unsigned char>(ch);
    if (c == '\n')
      out += "\\n";
    else if (c == '\r')
      out += "\\r";
    else if (c == '\t')
      out += "\\t";
    else if (c < 0x20 || c == 0x7f)
      out += std::string("\\x") + hex[c >> 4] + hex[c & 15];
    else
      out += ch;
  }
  return out;
}

int parse_int(const std::string& option, const std::string& text, int lo, int hi) {
  size_t used = 0;
  int x = 0;
  try {
    x = std::stoi(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size() || x < lo || x > hi)
    throw out_of_range(option, text, "a whole number", lo, hi, hi < std::numeric_limits<int>::max());
  return x;
}

double parse_number(const std::string& option, const std::string& text, double lo, double hi) {
  size_t used = 0;
  double x = 0;
  try {
    x = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  // inf and nan are refused whatever the range: no option means anything by them.
  if (used == 0 || used != text.size() || !std::isfinite(x) || !(x >= lo && x <= hi))
    throw out_of_range(option, text, "a finite number", lo, hi, hi < std::numeric_limits<double>::infinity());
  return x;
}

}  // namespace keysmith
