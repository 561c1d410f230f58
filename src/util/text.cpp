#include "util/text.hpp"

#include <fmt/format.h>

#include <algorithm>

#include "musel/error.hpp"

namespace musel::detail {

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos && !s.empty() && s.front() != ' ' &&
      s.back() != ' ' && s.front() != '#')
    return s;
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

std::size_t display_width(const std::string& s) {
  std::size_t n = 0;
  for (unsigned char c : s) n += (c & 0xC0) != 0x80;
  return n;
}

namespace {

std::string pad(const std::string& s, std::size_t w, bool left) {
  const std::size_t n = display_width(s);
  const std::string fill(w > n ? w - n : 0, ' ');
  return left ? s + fill : fill + s;
}

}  // namespace

std::string text_table(const std::vector<std::string>& header_in,
                       const std::vector<std::vector<std::string>>& rows_in, bool all_left) {
  // Cells hold names from the models: a table for people shows them printable (no terminal
  // escape codes), whatever the model says.
  std::vector<std::string> header;
  for (const auto& h : header_in) header.push_back(printable(h));
  std::vector<std::vector<std::string>> rows;
  rows.reserve(rows_in.size());
  for (const auto& r : rows_in) {
    std::vector<std::string> row;
    for (const auto& c : r) row.push_back(printable(c));
    rows.push_back(std::move(row));
  }
  std::vector<std::size_t> w(header.size(), 0);
  for (std::size_t i = 0; i < header.size(); ++i) w[i] = display_width(header[i]);
  for (const auto& r : rows)
    for (std::size_t i = 0; i < r.size() && i < w.size(); ++i)
      w[i] = std::max(w[i], display_width(r[i]));
  auto line = [&](const std::vector<std::string>& r) {
    std::string out;
    for (std::size_t i = 0; i < r.size(); ++i) {
      if (i) out += "  ";
      out += pad(r[i], i < w.size() ? w[i] : 0, all_left || i == 0);
    }
    while (!out.empty() && out.back() == ' ') out.pop_back();
    return out + '\n';
  };
  std::string out = line(header);
  for (const auto& r : rows) out += line(r);
  return out;
}

std::string md_table(const std::vector<std::string>& header,
                     const std::vector<std::vector<std::string>>& rows, bool numeric) {
  auto cell = [](const std::string& s) {
    std::string out;
    for (char c : s) {
      if (c == '|') out += '\\';
      out += c;
    }
    return out;
  };
  std::string out = "|";
  for (const auto& h : header) out += fmt::format(" {} |", cell(h));
  out += "\n|";
  for (std::size_t i = 0; i < header.size(); ++i) out += i == 0 || !numeric ? " --- |" : " ---: |";
  out += '\n';
  for (const auto& r : rows) {
    out += "|";
    for (const auto& c : r) out += fmt::format(" {} |", cell(c));
    out += '\n';
  }
  return out;
}

std::string gnuplot_double_quoted(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

std::string gnuplot_single_quoted(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    out += c;
    if (c == '\'') out += '\'';
  }
  return out + "'";
}

}  // namespace musel::detail
