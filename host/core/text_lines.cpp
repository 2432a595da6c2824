#include "host/core/text_lines.h"

#include <cerrno>
#include <cstring>
#include <fstream>

#include "host/core/errors.h"

namespace keysmith {

std::string_view trim_blanks(std::string_view s) {
  const auto blank = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; };
  while (!s.empty() && blank(s.front())) s.remove_prefix(1);
  while (!s.empty() && blank(s.back())) s.remove_suffix(1);
  return s;
}

void read_text_lines(const std::string& path, Comments comments,
                     const std::function<void(int number, std::string_view text)>& visit) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot open file: " + std::strerror(errno));
  std::string raw;
  int number = 0;
  while (std::getline(in, raw)) {
    ++number;
    std::string_view text(raw);
    if (comments == Comments::trailing) text = text.substr(0, text.find('#'));
    text = trim_blanks(text);
    if (text.empty() || text.front() == '#') continue;
    visit(number, text);
  }
  if (in.bad()) throw InputError(path + ": cannot read file");
}

}  // namespace keysmith
