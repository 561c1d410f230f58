#include "musel/error.hpp"

#include <fmt/format.h>
#include <algorithm>

namespace musel {

std::string diagnostic::str() const {
  std::string where = file;
  if (line > 0) {
    where += fmt::format(":{}", line);
    if (column > 0) where += fmt::format(":{}", column);
  }
  return where.empty() ? message : where + ": " + message;
}

namespace {
std::string join_diagnostics(const std::vector<diagnostic>& ds) {
  std::string out;
  for (const auto& d : ds) {
    if (!out.empty()) out += '\n';
    out += d.str();
  }
  return out;
}

std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = up;
    }
  }
  return row[b.size()];
}
}  // namespace

parse_error::parse_error(diagnostic d) : parse_error(std::vector<diagnostic>{std::move(d)}) {}

parse_error::parse_error(std::vector<diagnostic> ds)
    : std::runtime_error(join_diagnostics(ds)), diagnostics_(std::move(ds)) {}

std::string nearest_name(const std::string& wanted, const std::vector<std::string>& candidates) {
  const std::size_t limit = std::max<std::size_t>(2, wanted.size() / 3);
  std::string best;
  std::size_t best_distance = limit + 1;
  for (const auto& c : candidates) {
    std::size_t d = edit_distance(wanted, c);
    if (d < best_distance) {
      best_distance = d;
      best = c;
    }
  }
  return best;
}

std::string did_you_mean(const std::string& wanted, const std::vector<std::string>& candidates) {
  constexpr std::size_t longest = 200;
  if (wanted.size() > longest) return {};
  const std::size_t reach = std::max<std::size_t>(2, wanted.size() / 3);
  std::vector<std::string> near;
  for (const auto& c : candidates)
    if (c.size() + reach >= wanted.size() && c.size() <= wanted.size() + reach) near.push_back(c);
  std::string n = nearest_name(wanted, near);
  return n.empty() ? std::string{} : fmt::format(" (did you mean '{}'?)", n);
}

std::string printable(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (std::size_t i = 0; i < text.size(); ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    if (c < 0x20 || c == 0x7f) {
      out += fmt::format("\\x{:02x}", c);
    } else if (c == 0xc2 && i + 1 < text.size() &&
               static_cast<unsigned char>(text[i + 1]) >= 0x80 &&
               static_cast<unsigned char>(text[i + 1]) <= 0x9f) {
      out += fmt::format("\\x{:02x}", static_cast<unsigned char>(text[++i]));  // C1 control
    } else {
      out += static_cast<char>(c);
    }
  }
  return out;
}

std::string quote_for_message(std::string_view text) {
  std::string out = "'";
  std::size_t n = 0;
  for (char c : text) {
    if (++n > 40) {
      out += "...";
      break;
    }
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f)
      out += fmt::format("\\x{:02x}", static_cast<unsigned char>(c));
    else
      out += c;
  }
  return out + "'";
}

}  // namespace musel
