#pragma once
// Reading YAML documents field by field with located errors: the shared part of every
// field-by-field YAML reader (the robot's scenario and arena files, say). Every error is a
// parse_error at the node's file:line:column; unknown keys get a did-you-mean hint.
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace musel::detail {

class yaml_fields {
 public:
  using handler = std::function<void(const YAML::Node&)>;
  struct entry {
    std::string key;
    handler on;
  };

  /// `document` names the whole file in messages ("the scenario", "the arena scenario").
  yaml_fields(std::string source, std::string document)
      : source_(std::move(source)), document_(std::move(document)) {}

  const std::string& source() const noexcept { return source_; }

  /// The document of `text`; yaml-cpp's own errors located.
  YAML::Node load(const std::string& text) const;

  [[noreturn]] void fail(const YAML::Node& n, const std::string& message) const;

  /// The document of `text`, which must be a map with the format-version key `version_key`
  /// ("musel-arena"). `not_a_map` is the error for another document; a document without the
  /// key but with the key of a known other format (`others`: key, error) gets that error.
  YAML::Node load_versioned(const std::string& text, const std::string& version_key,
                            const std::string& not_a_map,
                            const std::vector<std::pair<std::string, std::string>>& others) const;
  /// The handler of the version key: 1 is the only version; `format` names it in the error.
  handler version_one(const std::string& key, const std::string& format) const;
  /// Runs a whole-document check and gives its model_error as a parse_error of the file.
  void check_document(const std::function<void()>& check) const;

  /// Calls each entry's handler for its key; unknown and repeated keys are errors. `where`
  /// is the map's dotted path ("" for the document itself).
  void map(const YAML::Node& node, const std::string& where,
           const std::vector<entry>& entries) const;

  std::string scalar(const YAML::Node& n, const std::string& what) const;
  double number(const YAML::Node& n, const std::string& what) const;  ///< finite
  long long integer(const YAML::Node& n, const std::string& what) const;

  /// Handlers that store a checked number: ≥ 0, and in [0, 1].
  handler rate(double& out, std::string what) const;
  handler probability(double& out, std::string what) const;

 private:
  std::string source_;
  std::string document_;
};

}  // namespace musel::detail
