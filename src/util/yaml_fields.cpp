// Field-by-field YAML reading with located errors (src/io/yaml_fields.hpp).
#include "util/yaml_fields.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>

#include "musel/error.hpp"

namespace musel::detail {

YAML::Node yaml_fields::load(const std::string& text) const {
  try {
    return YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw parse_error(diagnostic{source_, e.mark.is_null() ? 0 : e.mark.line + 1,
                                 e.mark.is_null() ? 0 : e.mark.column + 1, e.msg});
  }
}

void yaml_fields::fail(const YAML::Node& n, const std::string& message) const {
  const YAML::Mark m = n.Mark();
  throw parse_error(
      diagnostic{source_, m.is_null() ? 1 : m.line + 1, m.is_null() ? 1 : m.column + 1, message});
}

void yaml_fields::map(const YAML::Node& node, const std::string& where,
                      const std::vector<entry>& entries) const {
  if (!node.IsMap())
    fail(node, fmt::format("'{}' must be a map", where.empty() ? document_ : where));
  std::vector<std::string> keys;
  for (const auto& e : entries) keys.push_back(e.key);
  std::vector<std::string> seen;
  for (const auto& kv : node) {
    if (!kv.first.IsScalar()) fail(kv.first, "a key must be a plain name");
    const std::string key = kv.first.Scalar();
    if (std::find(seen.begin(), seen.end(), key) != seen.end())
      fail(kv.first, fmt::format("duplicate key '{}'", key));
    seen.push_back(key);
    auto it =
        std::find_if(entries.begin(), entries.end(), [&](const entry& e) { return e.key == key; });
    if (it == entries.end()) {
      fail(kv.first,
           fmt::format("unknown key '{}'{}{}", key, where.empty() ? "" : " in '" + where + "'",
                       did_you_mean(key, keys)));
    }
    it->on(kv.second);
  }
}

std::string yaml_fields::scalar(const YAML::Node& n, const std::string& what) const {
  if (!n.IsScalar()) fail(n, fmt::format("{} must be a single value", what));
  return n.Scalar();
}

double yaml_fields::number(const YAML::Node& n, const std::string& what) const {
  const std::string text = scalar(n, what);
  double v = 0.0;
  const char* b = text.data();
  const char* e = b + text.size();
  auto [p, ec] = std::from_chars(b, e, v);
  if (ec != std::errc() || p != e || !std::isfinite(v))
    fail(n, fmt::format("{} must be a number, got {}", what, quote_for_message(text)));
  return v;
}

long long yaml_fields::integer(const YAML::Node& n, const std::string& what) const {
  const std::string text = scalar(n, what);
  long long v = 0;
  auto [p, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || p != text.data() + text.size())
    fail(n, fmt::format("{} must be a whole number, got {}", what, quote_for_message(text)));
  return v;
}

yaml_fields::handler yaml_fields::rate(double& out, std::string what) const {
  return [this, &out, what](const YAML::Node& n) {
    const double v = number(n, what);
    if (v < 0.0) fail(n, fmt::format("{} must be >= 0, got {}", what, v));
    out = v;
  };
}

yaml_fields::handler yaml_fields::probability(double& out, std::string what) const {
  return [this, &out, what](const YAML::Node& n) {
    const double v = number(n, what);
    if (v < 0.0 || v > 1.0) fail(n, fmt::format("{} must be in [0, 1], got {}", what, v));
    out = v;
  };
}

YAML::Node yaml_fields::load_versioned(
    const std::string& text, const std::string& version_key, const std::string& not_a_map,
    const std::vector<std::pair<std::string, std::string>>& others) const {
  const YAML::Node doc = load(text);
  if (!doc.IsMap()) fail(doc, not_a_map);
  if (!doc[version_key]) {
    for (const auto& [key, message] : others)
      if (doc[key]) fail(doc, message);
    fail(doc, fmt::format("missing '{}: 1' (the format version)", version_key));
  }
  return doc;
}

yaml_fields::handler yaml_fields::version_one(const std::string& key,
                                              const std::string& format) const {
  return [this, key, format](const YAML::Node& v) {
    if (integer(v, key) != 1)
      fail(v, fmt::format("unsupported {} format version (this musel reads version 1)", format));
  };
}

void yaml_fields::check_document(const std::function<void()>& check) const {
  try {
    check();
  } catch (const model_error& e) {
    throw parse_error(diagnostic{source_, 0, 0, e.what()});
  }
}

}  // namespace musel::detail
