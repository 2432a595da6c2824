// Line-oriented text files with `#` comments (markers, pairs, region labels,
// contact pairs): one reader, so that they all open, number, trim and skip
// lines alike and fail with the same messages.
#pragma once

#include <functional>
#include <string>
#include <string_view>

namespace keysmith {

// Where a `#` starts a comment.
enum class Comments {
  whole_line,  // only as a line's first non-blank character: a '#' later in the line is text (a marker label)
  trailing,    // anywhere: the rest of the line is a comment
};

// Calls `visit(number, text)` for every line of the file at `path` (numbered
// from 1) that holds something once comments and the blanks around it are
// removed; `text` is valid during the call only. Only a regular file is
// read (input_file.h); throws its InputError "<path>: cannot open file:
// <reason>" or "<path>: cannot read file: <reason>"; exceptions from `visit`
// pass through.
void read_text_lines(const std::string& path, Comments comments,
                     const std::function<void(int number, std::string_view text)>& visit);

// `s` without leading and trailing blanks (space, \t, \r, \v, \f).
std::string_view trim_blanks(std::string_view s);

}  // namespace keysmith
