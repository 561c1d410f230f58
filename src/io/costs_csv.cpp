// Event costs of a plant: the `state,event,cost` CSV and applying cost entries by name.
#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "musel/io/model_file.hpp"
#include "util/files.hpp"
#include "util/text.hpp"

namespace musel {

namespace {

struct csv_field {
  std::string text;
  int column = 0;  // 1-based
  bool quoted = false;
};

bool is_blank(char c) {
  return c == ' ' || c == '\t';
}

class csv_reader {
 public:
  explicit csv_reader(std::string source) : source_(std::move(source)) {}

  std::vector<cost_entry> read(std::string_view text) {
    if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);  // a UTF-8 byte order mark
    std::vector<cost_entry> out;
    bool first_row = true;
    int line_no = 0;
    while (!text.empty()) {
      ++line_no;
      std::size_t end = text.find('\n');
      std::string_view line = text.substr(0, end);
      text.remove_prefix(end == std::string_view::npos ? text.size() : end + 1);
      if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      std::size_t first = 0;
      while (first < line.size() && is_blank(line[first])) ++first;
      if (first == line.size() || line[first] == '#') continue;

      std::vector<csv_field> fields;
      if (!split(line, line_no, fields)) continue;
      const bool header = first_row && is_header(fields);
      first_row = false;
      if (header) continue;
      if (fields.size() != 3) {
        report(line_no, fields.size() > 3 ? fields[3].column : 1,
               fmt::format("expected 3 fields (state,event,cost), got {}", fields.size()));
        continue;
      }
      if (fields[0].text.empty()) {
        report(line_no, fields[0].column, "empty state name");
        continue;
      }
      if (fields[1].text.empty()) {
        report(line_no, fields[1].column, "empty event name");
        continue;
      }
      auto value = cost(fields[2], line_no);
      if (!value) continue;
      out.push_back(cost_entry{std::move(fields[0].text), std::move(fields[1].text), *value,
                               diagnostic{source_, line_no, fields[0].column, {}}});
    }
    if (!diagnostics_.empty()) throw parse_error(std::move(diagnostics_));
    return out;
  }

 private:
  void report(int line, int column, std::string message) {
    diagnostics_.push_back(diagnostic{source_, line, column, std::move(message)});
    if (diagnostics_.size() >= 20) {
      diagnostics_.push_back(diagnostic{source_, 0, 0, "too many errors; stopping here"});
      throw parse_error(std::move(diagnostics_));
    }
  }

  // Splits one line into fields: RFC 4180 quoting ("" inside quotes is a quote), blanks around
  // unquoted fields trimmed. A quoted field may hold commas and `|` but not a line break.
  bool split(std::string_view line, int line_no, std::vector<csv_field>& fields) {
    std::size_t i = 0;
    while (true) {
      while (i < line.size() && is_blank(line[i])) ++i;
      csv_field f;
      f.column = static_cast<int>(i) + 1;
      if (i < line.size() && line[i] == '"') {
        f.quoted = true;
        ++i;
        bool closed = false;
        while (i < line.size()) {
          if (line[i] == '"') {
            if (i + 1 < line.size() && line[i + 1] == '"') {
              f.text += '"';
              i += 2;
              continue;
            }
            closed = true;
            ++i;
            break;
          }
          f.text += line[i++];
        }
        if (!closed) {
          report(line_no, f.column, "unterminated quoted field");
          return false;
        }
        while (i < line.size() && is_blank(line[i])) ++i;
        if (i < line.size() && line[i] != ',') {
          report(line_no, static_cast<int>(i) + 1,
                 "unexpected text after a quoted field (expected ',')");
          return false;
        }
      } else {
        std::size_t start = i;
        while (i < line.size() && line[i] != ',') {
          if (line[i] == '"') {
            report(line_no, static_cast<int>(i) + 1,
                   "a quote inside an unquoted field (quote the whole field)");
            return false;
          }
          ++i;
        }
        std::size_t stop = i;
        while (stop > start && is_blank(line[stop - 1])) --stop;
        f.text = std::string(line.substr(start, stop - start));
      }
      fields.push_back(std::move(f));
      if (i >= line.size()) return true;
      ++i;  // the comma
    }
  }

  static bool is_header(const std::vector<csv_field>& fields) {
    if (fields.size() != 3) return false;
    static constexpr std::string_view names[] = {"state", "event", "cost"};
    for (std::size_t k = 0; k < 3; ++k) {
      const std::string& t = fields[k].text;
      if (t.size() != names[k].size()) return false;
      for (std::size_t j = 0; j < t.size(); ++j)
        if (std::tolower(static_cast<unsigned char>(t[j])) != names[k][j]) return false;
    }
    return true;
  }

  std::optional<double> cost(const csv_field& f, int line_no) {
    std::string_view t = f.text;
    if (!t.empty() && t.front() == '+') t.remove_prefix(1);
    double v = 0.0;
    auto [ptr, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
    const bool whole =
        !t.empty() && ptr == t.data() + t.size() && !(t.size() < f.text.size() && t.front() == '-');
    if (ec == std::errc::result_out_of_range && whole) {
      report(line_no, f.column, fmt::format("cost {} is out of range", quote_for_message(f.text)));
      return std::nullopt;
    }
    if (ec != std::errc{} || !whole || !std::isfinite(v)) {
      report(line_no, f.column, fmt::format("cost {} is not a number", quote_for_message(f.text)));
      return std::nullopt;
    }
    if (v < 0.0) {
      report(line_no, f.column,
             fmt::format("cost {} is negative (event costs are in [0, 1))", f.text));
      return std::nullopt;
    }
    if (v >= 1.0) {
      report(line_no, f.column,
             fmt::format("cost {} is not below 1 (event costs are in [0, 1))", f.text));
      return std::nullopt;
    }
    return v;
  }

  std::string source_;
  std::vector<diagnostic> diagnostics_;
};

diagnostic located(const cost_entry& e, std::string message) {
  diagnostic d = e.where;
  d.message = std::move(message);
  return d;
}

}  // namespace

std::vector<cost_entry> parse_costs_csv(const std::string& text, const std::string& source) {
  return csv_reader(source).read(text);
}

std::vector<cost_entry> read_costs_csv(const std::filesystem::path& file) {
  return parse_costs_csv(detail::read_file(file, "the costs file"), file.string());
}

std::string to_costs_csv(const automaton& g) {
  if (!g.has_costs()) throw model_error("to_costs_csv: the automaton has no event costs");
  std::string out = "state,event,cost\n";
  for (state_id q = 0; q < g.num_states(); ++q) {
    const std::string s = detail::csv_field(g.state_name(q));
    for (std::size_t t = g.offsets()[q]; t < g.offsets()[q + 1]; ++t) {
      out +=
          fmt::format("{},{},{}\n", s, detail::csv_field(g.events().name(g.transitions()[t].event)),
                      g.costs()[t]);
    }
  }
  return out;
}

std::string to_string(missing_costs m) {
  switch (m) {
    case missing_costs::error:
      return "error";
    case missing_costs::zero:
      return "zero";
    case missing_costs::uniform:
      return "uniform";
  }
  return "error";
}

missing_costs parse_missing_costs(const std::string& name) {
  if (name == "error") return missing_costs::error;
  if (name == "zero") return missing_costs::zero;
  if (name == "uniform") return missing_costs::uniform;
  throw model_error(
      fmt::format("unknown treatment of missing costs {} (known: error, zero, uniform)",
                  quote_for_message(name)));
}

std::size_t apply_costs(automaton& g, const std::vector<cost_entry>& costs, missing_costs missing,
                        std::string source) {
  std::vector<double> values(g.num_transitions(), 0.0);
  std::map<std::size_t, const cost_entry*> given;
  std::vector<diagnostic> errors;
  std::vector<std::string> state_names;  // built on the first unknown name only
  auto fail = [&](diagnostic d) {
    errors.push_back(std::move(d));
    if (errors.size() >= 20) throw parse_error(std::move(errors));
  };
  for (const cost_entry& e : costs) {
    auto s = g.find_state(e.state);
    if (!s) {
      if (state_names.empty()) state_names = g.state_names();
      fail(located(e, fmt::format("unknown state {}{}", quote_for_message(e.state),
                                  did_you_mean(e.state, state_names))));
      continue;
    }
    auto ev = g.events().find(e.event);
    if (!ev) {
      fail(located(e, fmt::format("unknown event {}{}", quote_for_message(e.event),
                                  did_you_mean(e.event, g.events().names()))));
      continue;
    }
    std::size_t i = g.find_transition(*s, *ev);
    if (i == automaton::npos) {
      fail(located(e, fmt::format("state '{}' has no transition on event '{}', so it can have "
                                  "no cost",
                                  e.state, e.event)));
      continue;
    }
    if (!(e.cost >= 0.0 && e.cost < 1.0)) {
      fail(located(e, fmt::format("cost {} of state '{}', event '{}' is outside [0, 1)", e.cost,
                                  e.state, e.event)));
      continue;
    }
    if (auto [it, fresh] = given.emplace(i, &e); !fresh) {
      const diagnostic& first = it->second->where;
      fail(located(e,
                   fmt::format("duplicate cost for state '{}', event '{}'{}", e.state, e.event,
                               first.line > 0 ? fmt::format(" (first given at line {})", first.line)
                                              : std::string{})));
      continue;
    }
    values[i] = e.cost;
  }
  if (!errors.empty()) throw parse_error(std::move(errors));

  // Transitions without a row: never silently 0 (docs/model-format.md, "Event costs").
  if (source.empty() && !costs.empty()) source = costs.front().where.file;
  const auto offsets = g.offsets();
  std::size_t absent = 0;
  std::size_t first = automaton::npos;
  state_id first_state = 0;
  for (state_id q = 0; q < g.num_states(); ++q)
    for (std::size_t t = offsets[q]; t < offsets[q + 1]; ++t)
      if (!given.contains(t)) {
        if (absent++ == 0) {
          first = t;
          first_state = q;
        }
      }
  if (absent > 0 && missing == missing_costs::error)
    throw parse_error(diagnostic{
        source, 0, 0,
        fmt::format("no cost for state {}, event {}{}: {} of {} transitions have no row (give "
                    "each one a cost, or pass --missing-costs zero or uniform)",
                    quote_for_message(g.state_name(first_state)),
                    quote_for_message(g.events().name(g.transitions()[first].event)),
                    absent > 1 ? fmt::format(" and {} more", absent - 1) : std::string(), absent,
                    g.num_transitions())});
  if (absent > 0 && missing == missing_costs::uniform) {
    constexpr double theta = 0.01;  // identify's default residue
    for (state_id q = 0; q < g.num_states(); ++q) {
      double given_sum = 0.0;
      std::size_t m = 0;
      for (std::size_t t = offsets[q]; t < offsets[q + 1]; ++t)
        given.contains(t) ? void(given_sum += values[t]) : void(++m);
      if (m == 0) continue;
      const double share = (1.0 - theta - given_sum) / static_cast<double>(m);
      if (!(share > 0.0))
        throw parse_error(diagnostic{
            source, 0, 0,
            fmt::format("state {}: its given costs sum to {}, which leaves nothing below 1 - "
                        "{} for its {} transitions without a row (--missing-costs uniform)",
                        quote_for_message(g.state_name(q)), given_sum, theta, m)});
      for (std::size_t t = offsets[q]; t < offsets[q + 1]; ++t)
        if (!given.contains(t)) values[t] = share;
    }
  }
  g.set_costs(std::move(values));
  return missing == missing_costs::error ? 0 : absent;
}

}  // namespace musel
