#include "host/core/text_lines.h"

#include "host/core/input_file.h"

namespace keysmith {

std::string_view trim_blanks(std::string_view s) {
  const auto blank = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; };
  while (!s.empty() && blank(s.front())) s.remove_prefix(1);
  while (!s.empty() && blank(s.back())) s.remove_suffix(1);
  return s;
}

void read_text_lines(const std::string& path, Comments comments,
                     const std::function<void(int number, std::string_view text)>& visit) {
  const std::string content = read_regular_file(path);
  int number = 0;
  for (size_t pos = 0; pos < content.size();) {
    size_t end = content.find('\n', pos);
    if (end == std::string::npos) end = content.size();
    std::string_view text(content.data() + pos, end - pos);
    pos = end + 1;
    ++number;
    if (comments == Comments::trailing) text = text.substr(0, text.find('#'));
    text = trim_blanks(text);
    if (text.empty() || text.front() == '#') continue;
    visit(number, text);
  }
}

}  // namespace keysmith
