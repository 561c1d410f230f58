#pragma once
// Text encoders shared by every output of musel: CSV fields, aligned text tables, Markdown
// tables, and the quoting of strings in gnuplot scripts.
#include <string>
#include <vector>

namespace musel::detail {

/// A CSV field: the text itself, or quoted (quotes doubled) when it holds a comma, a quote or a
/// line break, is empty, starts with '#' (a comment to musel's readers) or has blanks at an end.
std::string csv_field(const std::string& s);

/// Display width of UTF-8 text (code points; the tables use no wide characters).
std::size_t display_width(const std::string& s);

/// A text table: the first column left-aligned, the others right-aligned (every column
/// left-aligned with all_left, for prose cells), two blanks between columns, no trailing blanks.
std::string text_table(const std::vector<std::string>& header,
                       const std::vector<std::vector<std::string>>& rows, bool all_left = false);

/// A Markdown table ('|' in cells escaped); numeric: every column but the first right-aligned.
std::string md_table(const std::vector<std::string>& header,
                     const std::vector<std::vector<std::string>>& rows, bool numeric = true);

/// A gnuplot double-quoted string (backslash escapes: titles and labels).
std::string gnuplot_double_quoted(const std::string& s);
/// A gnuplot single-quoted string (no escapes, a quote doubled: file names).
std::string gnuplot_single_quoted(const std::string& s);

}  // namespace musel::detail
